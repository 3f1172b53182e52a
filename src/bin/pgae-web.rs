//! The browser build of the notebook app (`bash scripts/build-web.sh`): starts eframe on the
//! page's canvas, restores the settings from the URL hash, and trains inside the frame loop.

#[cfg(target_arch = "wasm32")]
fn main() {
    use eframe::wasm_bindgen::JsCast as _;
    let web_options = eframe::WebOptions::default();
    wasm_bindgen_futures::spawn_local(async {
        let window = web_sys::window().expect("a browser window");
        let document = window.document().expect("a document");
        let canvas = document
            .get_element_by_id("pgae_canvas")
            .expect("index.html has <canvas id=\"pgae_canvas\">")
            .dyn_into::<web_sys::HtmlCanvasElement>()
            .expect("pgae_canvas is a canvas");
        let hash = window.location().hash().ok();
        let started = eframe::WebRunner::new()
            .start(
                canvas,
                web_options,
                Box::new(move |cc| {
                    Ok(Box::new(pgae::app::PgaeApp::from_creation_context(
                        cc,
                        hash.as_deref(),
                    )))
                }),
            )
            .await;
        if let Some(loading) = document.get_element_by_id("loading") {
            match started {
                Ok(()) => loading.remove(),
                Err(e) => loading.set_inner_html(&format!("pgae failed to start: {e:?}")),
            }
        }
    });
}

#[cfg(not(target_arch = "wasm32"))]
fn main() {
    eprintln!(
        "pgae-web is the browser build: run `bash scripts/build-web.sh` and `bash scripts/serve-web.sh`"
    );
}
