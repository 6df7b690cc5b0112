// An rpath to the folder holding libmujoco.so (MUJOCO_DYNAMIC_LINK_DIR, set in .cargo/config.toml), so the
// binary, tests and examples run without LD_LIBRARY_PATH. raap-executor uses this script too.
fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        let dir = std::fs::canonicalize(&dir).map(|p| p.display().to_string()).unwrap_or(dir);
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
