//! Puts the board's memory map (`memory-mps2-an386.x`, or with the
//! `board-stm32f405` feature `memory-stm32f405.x`) where cortex-m-rt's
//! link.x finds it as memory.x, and fixes the
//! controller's buffer capacities from `FLOCKTUNE_CAPACITY` ("N,K"
//! neighbours and obstacles; by default as many as a sense frame carries,
//! which is also the simulator's). The generated constants are checked
//! against the frame's capacities at compile time.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let stm32f405 = env::var_os("CARGO_FEATURE_BOARD_STM32F405").is_some();
    let memory = if stm32f405 { "memory-stm32f405.x" } else { "memory-mps2-an386.x" };
    fs::copy(memory, out.join("memory.x")).expect("the board's memory map is readable");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory-mps2-an386.x");
    println!("cargo:rerun-if-changed=memory-stm32f405.x");
    // cortex-m-rt's `device` feature includes device.x, where a device
    // crate names its interrupt handlers: the STM32F405's peripheral
    // access crate brings its own; on mps2-an386 the image's vectors all
    // point at the default handler (main.rs), so it names none.
    if !stm32f405 {
        fs::write(out.join("device.x"), "/* no named device interrupt handlers */\n")
            .expect("OUT_DIR is writable");
    }
    println!("cargo:rerun-if-env-changed=FLOCKTUNE_CAPACITY");
    println!("cargo:rerun-if-env-changed=FLOCKTUNE_MIN_TRIALS");
    // The built-in certificate policy: the fewest trials a certificate may
    // rest on (an image with keys takes the one provisioned with them).
    let min_trials = match env::var("FLOCKTUNE_MIN_TRIALS") {
        Err(_) => "flocktune_firmware::deploy::policy::GainPolicy::DEFAULT_MIN_TRIALS".to_owned(),
        Ok(n) => match n.trim().parse::<u32>() {
            Ok(n) if n > 0 => n.to_string(),
            _ => panic!("FLOCKTUNE_MIN_TRIALS must be a whole number of trials, at least 1, not {n:?}"),
        },
    };
    let (n, k) = match env::var("FLOCKTUNE_CAPACITY") {
        Err(_) => (
            "flocktune_shared::frame::FRAME_NEIGHBOURS".to_owned(),
            "flocktune_shared::frame::FRAME_OBSTACLES".to_owned(),
        ),
        Ok(spec) => {
            let parsed: Vec<usize> =
                spec.split(',').map(|x| x.trim().parse().ok()).collect::<Option<_>>().unwrap_or_default();
            let [n, k] = parsed[..] else {
                panic!("FLOCKTUNE_CAPACITY must be \"N,K\" (neighbours, obstacles), not {spec:?}");
            };
            (n.to_string(), k.to_string())
        }
    };
    fs::write(
        out.join("capacity.rs"),
        format!(
            "/// Neighbours the controller holds.\npub const NEIGHBOURS: usize = {n};\n\
             /// The fewest trials the built-in certificate policy asks for.\npub const MIN_TRIALS: u32 = {min_trials};\n\
             /// Obstacles the controller holds.\npub const OBSTACLES: usize = {k};\n\
             const _: () = assert!(\n    NEIGHBOURS <= flocktune_shared::frame::FRAME_NEIGHBOURS\n        \
             && OBSTACLES <= flocktune_shared::frame::FRAME_OBSTACLES,\n    \
             \"FLOCKTUNE_CAPACITY: a sense frame carries at most FRAME_NEIGHBOURS neighbours and FRAME_OBSTACLES obstacles\"\n);\n"
        ),
    )
    .expect("OUT_DIR is writable");
}
