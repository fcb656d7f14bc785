//! The checked-in C header is the one cbindgen generates from the crate.

use std::path::Path;

#[test]
fn checked_in_header_is_current() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("clib/cbindgen.toml reads");
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_src(dir.join("src/lib.rs"))
        .generate()
        .expect("cbindgen generates the header");
    let mut generated = Vec::new();
    bindings.write(&mut generated);
    let path = dir.join("include/flocktune.h");
    if std::env::var_os("FLOCKTUNE_BLESS").is_some() {
        std::fs::write(&path, &generated).expect("include/flocktune.h is written");
        return;
    }
    let checked_in = std::fs::read(&path).unwrap_or_default();
    assert!(
        checked_in == generated,
        "clib/include/flocktune.h is stale: FLOCKTUNE_BLESS=1 cargo test -p flocktune-c --test header writes it again"
    );
}
