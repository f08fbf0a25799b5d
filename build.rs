//! Sets `cfg(hypre)` where the `boomeramg` feature is on and hypre-sys found hypre at build
//! time (its `available`, read as DEP_HYPRE64M_AVAILABLE): only then is
//! `pressure::boomeramg` compiled. Without it, a case that asks for BoomerAMG is refused.
fn main() {
    println!("cargo:rustc-check-cfg=cfg(hypre)");
    println!("cargo:rerun-if-env-changed=DEP_HYPRE64M_AVAILABLE");
    if std::env::var("DEP_HYPRE64M_AVAILABLE").as_deref() == Ok("1") {
        println!("cargo:rustc-cfg=hypre");
    }
}
