//! Puts memory.x where cortex-m-rt's link.x finds it, and fixes the
//! controller's buffer capacities from `FLOCKTUNE_CAPACITY` ("N,K"
//! neighbours and obstacles; default "64,8", the simulator's).
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("memory.x is readable");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-env-changed=FLOCKTUNE_CAPACITY");
    let spec = env::var("FLOCKTUNE_CAPACITY").unwrap_or_else(|_| "64,8".to_owned());
    let parsed: Vec<usize> =
        spec.split(',').map(|x| x.trim().parse().ok()).collect::<Option<_>>().unwrap_or_default();
    let [n, k] = parsed[..] else {
        panic!("FLOCKTUNE_CAPACITY must be \"N,K\" (neighbours, obstacles), not {spec:?}");
    };
    assert!(n <= 64 && k <= 8, "FLOCKTUNE_CAPACITY: at most 64 neighbours and 8 obstacles fit a sense frame");
    fs::write(
        out.join("capacity.rs"),
        format!(
            "/// Neighbours the controller holds.\npub const NEIGHBOURS: usize = {n};\n\
             /// Obstacles the controller holds.\npub const OBSTACLES: usize = {k};\n"
        ),
    )
    .expect("OUT_DIR is writable");
}
