//! The `pgae` command line.

mod cli;

/// mimalloc instead of glibc's malloc: the update allocates and frees a few dozen tensors of
/// 1–64 KiB per minibatch, where glibc's bins and consolidation were ≈ 8 % of a CartPole run
/// (docs/benchmarks.md). The library keeps its host's allocator (the Python module).
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    cli::main()
}
