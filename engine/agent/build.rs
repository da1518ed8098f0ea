//! Compiles `csrc/jpeg_turbo.c` against the system's libjpeg (libjpeg-turbo) when its headers
//! are installed, and turns on `cfg(bumble_libjpeg)`: JPEG encoding then runs on libjpeg-turbo,
//! about 2.5 times faster here than the pure-Rust `jpeg-encoder`, which stays as the fallback
//! when the headers are missing (a warning says so) or `BUMBLE_NO_LIBJPEG` is set.

fn main() {
    println!("cargo::rustc-check-cfg=cfg(bumble_libjpeg)");
    println!("cargo::rerun-if-changed=csrc/jpeg_turbo.c");
    println!("cargo::rerun-if-env-changed=BUMBLE_NO_LIBJPEG");
    if std::env::var_os("BUMBLE_NO_LIBJPEG").is_some() {
        println!("cargo::warning=BUMBLE_NO_LIBJPEG is set: JPEG encoding uses jpeg-encoder");
        return;
    }
    // libjpeg.pc names the include and library folders where they are not the default ones
    let lib = pkg_config::Config::new()
        .cargo_metadata(false)
        .probe("libjpeg")
        .ok();
    let mut build = cc::Build::new();
    build.file("csrc/jpeg_turbo.c").opt_level(2).warnings(true);
    for dir in lib.iter().flat_map(|l| &l.include_paths) {
        build.include(dir);
    }
    match build.try_compile("bumble_jpeg_turbo") {
        Ok(()) => {
            for dir in lib.iter().flat_map(|l| &l.link_paths) {
                println!("cargo::rustc-link-search=native={}", dir.display());
            }
            println!("cargo::rustc-link-lib=jpeg");
            println!("cargo::rustc-cfg=bumble_libjpeg");
        }
        Err(e) => println!(
            "cargo::warning=libjpeg-turbo's headers were not found ({e}): JPEG encoding falls \
             back to jpeg-encoder, about 2.5x slower. On Debian: apt-get install \
             libjpeg62-turbo-dev; on Ubuntu: libjpeg-turbo8-dev; on Fedora: libjpeg-turbo-devel"
        ),
    }
}
