//! Bindings to Debian's hypre 64m build (`apt-get install libhypre64m-dev`): the headers
//! in /usr/include/hypre64m (or `HYPRE_INCLUDE_DIR`), the library libHYPRE64m (or
//! `HYPRE_LIB_DIR` / `HYPRE_LIB`). MPI's types are left out of the bindings and taken
//! from mpi-sys, so that only one crate in a build declares MPI.
use std::env;
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=wrapper.h");
    println!("cargo:rerun-if-env-changed=HYPRE_INCLUDE_DIR");
    println!("cargo:rerun-if-env-changed=HYPRE_LIB_DIR");
    println!("cargo:rerun-if-env-changed=HYPRE_LIB");
    let include = env::var("HYPRE_INCLUDE_DIR").unwrap_or_else(|_| "/usr/include/hypre64m".into());
    println!("cargo:rustc-check-cfg=cfg(hypre_openmp)");
    let out = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    if !PathBuf::from(&include).join("HYPRE.h").exists() {
        // No hypre: no bindings, and the crates above leave BoomerAMG out (they read
        // `available` as DEP_HYPRE64M_AVAILABLE). The build says so.
        println!(
            "cargo:warning=hypre not found ({include}/HYPRE.h): this build has no BoomerAMG. \
             Install hypre's 64-bit-index build (Debian: apt-get install libhypre64m-dev, \
             or run scripts/setup) or set HYPRE_INCLUDE_DIR, then rebuild."
        );
        println!("cargo:available=0");
        std::fs::write(out.join("bindings.rs"), "")
            .expect("hypre-sys: cannot write the (empty) bindings");
        return;
    }
    println!("cargo:available=1");
    if let Ok(dir) = env::var("HYPRE_LIB_DIR") {
        println!("cargo:rustc-link-search=native={dir}");
    }
    let lib = env::var("HYPRE_LIB").unwrap_or_else(|_| "HYPRE64m".into());
    println!("cargo:rustc-link-lib={lib}");
    // A build with OpenMP: its threads are set to the caller's (`omp_set_num_threads`).
    let config =
        std::fs::read_to_string(PathBuf::from(&include).join("HYPRE_config.h")).unwrap_or_default();
    if config.contains("#define HYPRE_USING_OPENMP") {
        println!("cargo:rustc-cfg=hypre_openmp");
        println!("cargo:rustc-link-lib=gomp");
    }

    let mpi = build_probe_mpi::probe().unwrap_or_else(|e| panic!("hypre-sys: no MPI found: {e:?}"));
    let mut b = bindgen::builder()
        .header("wrapper.h")
        .clang_arg(format!("-I{include}"))
        .allowlist_function("HYPRE_.*")
        .allowlist_function("hypre_ParCSRMatrix(Create|Initialize|Destroy|SetNumNonzeros)")
        .allowlist_function("hypre_MatvecCommPkgCreate")
        .allowlist_type("hypre_ParCSRMatrix(_struct)?")
        .allowlist_type("hypre_CSRMatrix")
        .allowlist_var("HYPRE_.*")
        .allowlist_type("HYPRE_.*")
        .blocklist_type("MPI_.*")
        .blocklist_type("ompi_.*")
        .blocklist_type("_?ompi_.*")
        .layout_tests(false);
    for dir in &mpi.include_paths {
        b = b.clang_arg(format!("-I{}", dir.display()));
    }
    let bindings = b
        .generate()
        .expect("hypre-sys: bindgen failed on hypre's headers");
    bindings
        .write_to_file(out.join("bindings.rs"))
        .expect("hypre-sys: cannot write the bindings");
}
