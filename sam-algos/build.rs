//! Build script of a package that links MuJoCo through sam-envs: an rpath to the MuJoCo library
//! directory for this package's own tests, examples and benches, so that they run without
//! `LD_LIBRARY_PATH` (`cargo::rustc-link-arg` reaches only the targets of the package whose build
//! script prints it). sam-envs' build script provides the library itself (it runs before anything
//! here is linked). Without `MUJOCO_DYNAMIC_LINK_DIR` (MuJoCo found through pkg-config, e.g.
//! installed by `tools/install_mujoco.sh`) the system's library path serves and nothing is
//! emitted.
//!
//! It also sets `sam_share_generics` when this package builds at opt-level 0 or 1, where rustc
//! shares generic instances between crates: the default backend's pipelines are then compiled
//! once here (`src/instantiate.rs`) instead of in every test binary and example.

fn main() {
    println!("cargo::rustc-check-cfg=cfg(sam_share_generics)");
    if matches!(std::env::var("OPT_LEVEL").as_deref(), Ok("0" | "1")) {
        println!("cargo::rustc-cfg=sam_share_generics");
    }
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-env-changed=DOCS_RS");
    if std::env::var_os("DOCS_RS").is_some() {
        return;
    }
    if let Some(dir) = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR") {
        let dir = std::path::PathBuf::from(dir);
        let dir = dir.canonicalize().unwrap_or(dir);
        println!("cargo::rustc-link-arg=-Wl,-rpath,{}", dir.display());
    }
}
