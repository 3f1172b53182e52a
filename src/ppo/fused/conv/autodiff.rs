//! The convolutions' Autodiff nodes: the backward passes over the host kernels.

use super::*;

/// Which of the two weighted layers an autodiff node is.
#[derive(Debug, Clone, Copy)]
enum Layer {
    Conv,
    Deconv,
}

/// The autodiff node of a layer with input, weight and bias (`conv3x3`, `deconv3x3`, the
/// latter with its ReLU when `relu`): the forward pass on the inner backend, and a backward
/// pass that computes only the gradients whose parents are tracked.
fn xwb_node<B: Backend + ConvOps, C: CheckpointStrategy>(
    layer: Layer,
    x: FloatTensor<Autodiff<B, C>>,
    w: FloatTensor<Autodiff<B, C>>,
    b: FloatTensor<Autodiff<B, C>>,
    relu: bool,
) -> FloatTensor<Autodiff<B, C>> {
    #[derive(Debug)]
    struct Node(Layer);

    impl<B: Backend + ConvOps> Backward<B, 3> for Node {
        /// x (for W's gradient), W (for x's), each kept only when needed; the output when a
        /// ReLU follows (its backward reads it).
        type State = (
            Option<FloatTensor<B>>,
            Option<FloatTensor<B>>,
            Option<FloatTensor<B>>,
        );

        fn backward(
            self,
            ops: Ops<Self::State, 3>,
            grads: &mut Gradients,
            _checkpointer: &mut Checkpointer,
        ) {
            let (x, w, y) = ops.state;
            let [node_x, node_w, node_b] = ops.parents;
            let gy = grads.consume::<B>(&ops.node);
            let gz = match y {
                Some(y) => B::relu_output_backward(y, gy),
                None => gy,
            };
            if let (Some(node), Some(x)) = (node_w, x) {
                let gw = match self.0 {
                    Layer::Conv => B::conv3x3_backward_weight(x, gz.clone()),
                    Layer::Deconv => B::deconv3x3_backward_weight(x, gz.clone()),
                };
                grads.register::<B>(node.id, gw);
            }
            if let Some(node) = node_b {
                grads.register::<B>(node.id, B::rows_sum(gz.clone()));
            }
            if let (Some(node), Some(w)) = (node_x, w) {
                let gx = match self.0 {
                    Layer::Conv => B::conv3x3_backward_input(gz, w),
                    Layer::Deconv => B::deconv3x3_backward_input(gz, w),
                };
                grads.register::<B>(node.id, gx);
            }
        }
    }

    let forward = |x, w, b| match layer {
        Layer::Conv => B::conv3x3(x, w, b),
        Layer::Deconv => B::deconv3x3(x, w, b, relu),
    };
    let (x_tracked, w_tracked) = (x.is_tracked(), w.is_tracked());
    let (xp, x_node) = x.into_parts();
    let (wp, w_node) = w.into_parts();
    let (bp, b_node) = b.into_parts();
    match Node(layer)
        .prepare::<C>([x_node, w_node, b_node])
        .compute_bound()
        .stateful()
    {
        OpsKind::Tracked(prep) => {
            let y = forward(xp.clone(), wp.clone(), bp);
            let state = (
                w_tracked.then_some(xp),
                x_tracked.then_some(wp),
                relu.then(|| y.clone()),
            );
            prep.finish(state, y)
        }
        OpsKind::UnTracked(prep) => prep.finish(forward(xp, wp, bp)),
    }
}

impl<B: Backend + ConvOps, C: CheckpointStrategy> ConvOps for Autodiff<B, C> {
    fn conv3x3(
        x: FloatTensor<Self>,
        w: FloatTensor<Self>,
        b: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        xwb_node::<B, C>(Layer::Conv, x, w, b, false)
    }

    fn pool_relu(z: FloatTensor<Self>, relu: bool) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct Pool;

        impl<B: Backend + ConvOps> Backward<B, 1> for Pool {
            type State = (FloatTensor<B>, FloatTensor<B>, bool);

            fn backward(
                self,
                ops: Ops<Self::State, 1>,
                grads: &mut Gradients,
                _checkpointer: &mut Checkpointer,
            ) {
                let (z, y, relu) = ops.state;
                let [node] = ops.parents;
                let gy = grads.consume::<B>(&ops.node);
                if let Some(node) = node {
                    grads.register::<B>(node.id, B::pool_relu_backward(z, y, gy, relu));
                }
            }
        }

        let (zp, node) = z.into_parts();
        match Pool.prepare::<C>([node]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let y = B::pool_relu(zp.clone(), relu);
                prep.finish((zp, y.clone(), relu), y)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::pool_relu(zp, relu)),
        }
    }

    fn deconv3x3(
        x: FloatTensor<Self>,
        w: FloatTensor<Self>,
        b: FloatTensor<Self>,
        relu: bool,
    ) -> FloatTensor<Self> {
        xwb_node::<B, C>(Layer::Deconv, x, w, b, relu)
    }

    fn conv3x3_backward_input(_gz: FloatTensor<Self>, _w: FloatTensor<Self>) -> FloatTensor<Self> {
        unreachable!("backward passes run on the inner backend")
    }
    fn conv3x3_backward_weight(_x: FloatTensor<Self>, _gz: FloatTensor<Self>) -> FloatTensor<Self> {
        unreachable!("backward passes run on the inner backend")
    }
    fn pool_relu_backward(
        _z: FloatTensor<Self>,
        _y: FloatTensor<Self>,
        _gy: FloatTensor<Self>,
        _relu: bool,
    ) -> FloatTensor<Self> {
        unreachable!("backward passes run on the inner backend")
    }
    fn deconv3x3_backward_input(
        _gz: FloatTensor<Self>,
        _w: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        unreachable!("backward passes run on the inner backend")
    }
    fn deconv3x3_backward_weight(
        _x: FloatTensor<Self>,
        _gz: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        unreachable!("backward passes run on the inner backend")
    }
    fn relu_output_backward(_y: FloatTensor<Self>, _gy: FloatTensor<Self>) -> FloatTensor<Self> {
        unreachable!("backward passes run on the inner backend")
    }
    fn rows_sum(_g: FloatTensor<Self>) -> FloatTensor<Self> {
        unreachable!("backward passes run on the inner backend")
    }
}
