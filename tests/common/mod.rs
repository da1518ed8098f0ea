//! What the end-to-end tests of the binary share: the binary run from the repository root,
//! the repository root (the shipped bundle), a trace's journal, a folder copy, painting cells
//! of a map free (a doorway a SLAM run saw closed), a free loopback port and a server process
//! killed when the test ends.
#![allow(dead_code)]

use std::path::Path;
use std::process::Command;

/// A TCP port free on 127.0.0.1 now.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// A child process (`bumble sim serve`, …) killed and reaped when dropped, pass or fail.
pub struct Server(pub std::process::Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `bumble sim serve --ros2 --gsam 127.0.0.1:PORT` of `task_args` on DDS domain `domain`, its
/// output in `log`, once its Grounded-SAM endpoint answers (the simulator is built): the server
/// and its endpoint's port. Err with the log when it does not start within 120 s.
pub fn serve_ros2(task_args: &[&str], domain: u16, log: &Path) -> Result<(Server, u16), String> {
    let port = free_port();
    let file = std::fs::File::create(log).expect("log");
    let server = Server(
        bumble()
            .args([
                "sim",
                "serve",
                "--ros2",
                "--gsam",
                &format!("127.0.0.1:{port}"),
            ])
            .args(["--max-secs", "900"])
            .args(task_args)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .stdout(file.try_clone().expect("log"))
            .stderr(file)
            .spawn()
            .expect("sim serve"),
    );
    let end = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        if std::time::Instant::now() >= end {
            return Err(format!(
                "sim serve did not start: {}",
                std::fs::read_to_string(log).unwrap_or_default()
            ));
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    Ok((server, port))
}

/// The `bumble` binary, run from the repository root (the shipped bundle).
pub fn bumble() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_bumble"));
    c.current_dir(root());
    c
}

/// The repository root.
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A trace folder's `journal.jsonl`, one JSON value per line.
pub fn journal(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("journal.jsonl"))
        .expect("journal.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).expect("every journal line is JSON"))
        .collect()
}

/// Copies the folder `from` into `to` (created), recursively.
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("read_dir").flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).expect("copy");
        }
    }
}

/// Paints the cells of a map_server PGM (binary P5, origin 0, 0) within a rectangle free (254):
/// centred at `centre`, `half_along_m` either side along `dir_rad`, `half_across_m` across.
pub fn clear_cells(
    pgm: &Path,
    resolution_m: f64,
    centre: [f64; 2],
    dir_rad: f64,
    half_along_m: f64,
    half_across_m: f64,
) {
    let bytes = std::fs::read(pgm).expect("read pgm");
    // the shared maps are read-only, and a copy keeps the mode
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::set_permissions(pgm, std::fs::Permissions::from_mode(0o644))
        .expect("make the copy writable");
    // header: P5, (comments), width, height, maxval, one whitespace byte
    let mut fields = Vec::new();
    let mut i = 0;
    while fields.len() < 4 {
        while bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        if bytes[i] == b'#' {
            while bytes[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        let start = i;
        while !bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        fields.push(String::from_utf8_lossy(&bytes[start..i]).into_owned());
    }
    let data_at = i + 1;
    let (w, h): (usize, usize) = (fields[1].parse().expect("w"), fields[2].parse().expect("h"));
    let mut out = bytes.clone();
    let (ux, uy) = (dir_rad.cos(), dir_rad.sin());
    for row in 0..h {
        for col in 0..w {
            let x = (col as f64 + 0.5) * resolution_m - centre[0];
            let y = ((h - 1 - row) as f64 + 0.5) * resolution_m - centre[1];
            let along = x * ux + y * uy;
            let across = -x * uy + y * ux;
            if along.abs() <= half_along_m && across.abs() <= half_across_m {
                out[data_at + row * w + col] = 254;
            }
        }
    }
    std::fs::write(pgm, out).expect("write pgm");
}

/// A copy of the shipped bundle (buildings, skills, prompts, memory, manifest) in `to`.
pub fn bundle_copy(to: &Path) {
    for d in ["buildings.d", "skills.d", "prompts.d", "memory.d"] {
        if root().join(d).exists() {
            copy_dir(&root().join(d), &to.join(d));
        }
    }
    std::fs::copy(root().join("bumble.yaml"), to.join("bumble.yaml")).expect("bumble.yaml");
}

/// How two RGB images of one size differ.
#[derive(Debug, Clone, Copy)]
pub struct ImageDiff {
    /// Mean absolute difference per channel, 8-bit levels.
    pub mean_abs: f64,
    /// The largest difference of a channel.
    pub max_abs: u8,
    /// The share of pixels whose every channel is within 8 levels.
    pub within_8: f64,
}

/// Compares two image files pixel by pixel (panics when they differ in size).
pub fn image_diff(a: &Path, b: &Path) -> ImageDiff {
    let open = |p: &Path| {
        image::open(p)
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
            .to_rgb8()
    };
    let (a, b) = (open(a), open(b));
    assert_eq!(a.dimensions(), b.dimensions(), "image sizes");
    let (mut sum, mut max, mut close) = (0u64, 0u8, 0u64);
    for (p, q) in a.pixels().zip(b.pixels()) {
        let d = [0, 1, 2].map(|i| p.0[i].abs_diff(q.0[i]));
        sum += d.iter().map(|&x| u64::from(x)).sum::<u64>();
        max = max.max(*d.iter().max().unwrap_or(&0));
        close += u64::from(d.iter().all(|&x| x <= 8));
    }
    let n = u64::from(a.width()) * u64::from(a.height());
    ImageDiff {
        mean_abs: sum as f64 / (3 * n) as f64,
        max_abs: max,
        within_8: close as f64 / n as f64,
    }
}
