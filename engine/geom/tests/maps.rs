//! map_server conformance and map I/O tests against real ROS maps.
mod common;

use bumble_geom::map::{FREE, OCCUPIED, UNKNOWN};
use bumble_geom::{Cell, ErrorKind, MapInfo, MapMode, OccupancyGrid, Pose2};
use common::maps_dir;

fn expected() -> (u32, u32, Vec<i8>) {
    let text = std::fs::read_to_string(maps_dir().join("map-server-testmap/expected-trinary.json"))
        .expect("expected json");
    let v: serde_json::Value = serde_json::from_str(&text).expect("json");
    let data = v["data"]
        .as_array()
        .expect("data")
        .iter()
        .map(|x| x.as_i64().expect("int") as i8)
        .collect();
    (
        v["width"].as_u64().expect("w") as u32,
        v["height"].as_u64().expect("h") as u32,
        data,
    )
}

#[test]
fn testmap_png_pgm_bmp_all_load_to_map_servers_grid() {
    let dir = maps_dir().join("map-server-testmap");
    let base = MapInfo::load(&dir.join("testmap.yaml")).expect("yaml");
    let (w, h, data) = expected();
    for ext in ["png", "pgm", "bmp"] {
        let mut info = base.clone();
        info.image = format!("testmap.{ext}").into();
        let g =
            OccupancyGrid::from_info(&info, &dir, None).unwrap_or_else(|e| panic!("{ext}: {e}"));
        assert_eq!((g.width(), g.height()), (w, h), "{ext}");
        assert_eq!(g.data(), &data[..], "{ext}");
        assert_eq!(g.origin(), Pose2::new(2.0, 3.0, 1.0));
        assert_eq!(g.resolution_m(), 0.1);
    }
    let g = OccupancyGrid::load_yaml(&dir.join("testmap.yaml")).expect("load_yaml");
    assert_eq!(g.data(), &data[..]);
}

#[test]
fn invalid_image_yaml_names_the_missing_image() {
    let yaml = maps_dir().join("map-server-testmap/invalid_image.yaml");
    let e = OccupancyGrid::load_yaml(&yaml).expect_err("must fail");
    assert_eq!(e.kind(), ErrorKind::ImageMissing);
    assert!(e.path().expect("path").ends_with("invalid.png"));
    let msg = e.to_string();
    assert!(
        msg.contains("image missing")
            && msg.contains("invalid.png")
            && msg.contains("invalid_image.yaml"),
        "{msg}"
    );
}

#[test]
fn willow_and_depot_load_unchanged_and_round_trip() {
    let tmp = tempfile::tempdir().expect("tmp");
    for (yaml, w, h, res) in [
        ("willow/willow-2010-02-18-0.10.yaml", 566, 608, 0.1),
        ("nav2-depot/depot.yaml", 604, 307, 0.05),
    ] {
        let g = OccupancyGrid::load_yaml(&maps_dir().join(yaml)).expect(yaml);
        assert_eq!((g.width(), g.height(), g.resolution_m()), (w, h, res));
        assert!(
            g.data()
                .iter()
                .all(|v| [FREE, OCCUPIED, UNKNOWN].contains(v))
        );
        assert!(
            g.data().iter().filter(|&&v| v == FREE).count() > 10_000,
            "{yaml} has free space"
        );
        assert!(g.data().contains(&OCCUPIED));
        // independent check of the flip and threshold on the raw PGM
        let img = image::open(maps_dir().join(yaml).with_extension("pgm"))
            .expect("pgm")
            .to_luma8();
        for (x, y) in [(0u32, 0u32), (w / 2, h / 2), (w - 1, h - 1), (17, h - 3)] {
            let p = (255.0 - f64::from(img.get_pixel(x, y).0[0])) / 255.0;
            let thr = MapInfo::load(&maps_dir().join(yaml)).expect("info");
            let want = if p > thr.occupied_thresh {
                OCCUPIED
            } else if p < thr.free_thresh {
                FREE
            } else {
                UNKNOWN
            };
            assert_eq!(
                g.get(Cell { x, y: h - 1 - y }),
                Some(want),
                "{yaml} pixel {x},{y}"
            );
        }
        let out = tmp.path().join("saved.yaml");
        g.save(&out).expect("save");
        let back = OccupancyGrid::load_yaml(&out).expect("reload");
        assert_eq!(back, g, "{yaml} round-trips");
    }
}

#[test]
fn scale_grid_round_trips_through_raw_mode() {
    let data: Vec<i8> = (0..12).map(|i| [0, 100, -1, 37, 99, 1][i % 6]).collect();
    let g = OccupancyGrid::new(4, 3, 0.05, Pose2::new(-1.0, 2.5, 0.0), data).expect("grid");
    let tmp = tempfile::tempdir().expect("tmp");
    let info = g.save(&tmp.path().join("m.yaml")).expect("save");
    assert_eq!(info.mode, MapMode::Raw);
    assert_eq!(
        OccupancyGrid::load_yaml(&tmp.path().join("m.yaml")).expect("load"),
        g
    );
}

#[test]
fn yaml_parsing_follows_map_server_keys() {
    let y = "image: a.pgm\nresolution: 0.05\norigin: [1, -2.5, 0]\nnegate: true\noccupied_thresh: 0.65\nfree_thresh: 0.25\n";
    let info = MapInfo::from_yaml_str(y, None).expect("parse");
    assert!(info.negate);
    assert_eq!(info.mode, MapMode::Trinary);
    assert_eq!(info.origin, [1.0, -2.5, 0.0]);
    let scale = MapInfo::from_yaml_str(&y.replace("negate: true", "negate: 0\nmode: scale"), None)
        .expect("scale");
    assert!(!scale.negate);
    assert_eq!(scale.mode, MapMode::Scale);
    let e =
        MapInfo::from_yaml_str(&format!("{y}resolutoin: 0.1\n"), None).expect_err("unknown key");
    assert_eq!(e.kind(), ErrorKind::YamlInvalid);
    assert!(e.to_string().contains("resolutoin"), "{e}");
    let e = MapInfo::from_yaml_str(&y.replace("negate: true", "negate: 2"), None)
        .expect_err("negate 2");
    assert_eq!(e.kind(), ErrorKind::YamlInvalid);
    let e = MapInfo::from_yaml_str("image: a.pgm\n", None).expect_err("missing keys");
    assert!(e.to_string().contains("resolution"), "{e}");
    assert!(MapInfo::from_yaml_str(": : [", None).is_err());
}

#[test]
fn problems_lists_every_semantic_fault_with_its_key() {
    let info = MapInfo {
        image: "".into(),
        resolution_m: 0.0,
        origin: [0.0, f64::NAN, 0.0],
        negate: false,
        occupied_thresh: 1.5,
        free_thresh: 0.3,
        mode: MapMode::Trinary,
    };
    let fields: Vec<_> = info.problems().iter().map(|p| p.field).collect();
    assert_eq!(fields, ["resolution", "origin", "occupied_thresh", "image"]);
    let swapped = MapInfo {
        image: "a.pgm".into(),
        resolution_m: 0.1,
        origin: [0.0; 3],
        occupied_thresh: 0.2,
        free_thresh: 0.6,
        ..info.clone()
    };
    let p = swapped.problems();
    assert_eq!(p.len(), 1);
    assert_eq!(p[0].field, "free_thresh");
    assert!(!p[0].hint.is_empty());
    let tmp = tempfile::tempdir().expect("tmp");
    let e = OccupancyGrid::from_info(&info, tmp.path(), None).expect_err("invalid");
    assert_eq!(e.kind(), ErrorKind::MapInvalid);
    assert_eq!(e.problems().len(), 4);
}

#[test]
fn unreadable_image_and_zero_size_are_errors() {
    let tmp = tempfile::tempdir().expect("tmp");
    std::fs::write(tmp.path().join("bad.pgm"), b"this is not an image").expect("write");
    std::fs::write(tmp.path().join("m.yaml"), "image: bad.pgm\nresolution: 0.1\norigin: [0,0,0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").expect("write");
    let e = OccupancyGrid::load_yaml(&tmp.path().join("m.yaml")).expect_err("bad image");
    assert_eq!(e.kind(), ErrorKind::ImageUnreadable);
    assert!(e.path().expect("path").ends_with("bad.pgm"));
    let e = OccupancyGrid::load_yaml(&tmp.path().join("nope.yaml")).expect_err("no yaml");
    assert_eq!(e.kind(), ErrorKind::YamlUnreadable);
    assert!(OccupancyGrid::new(3, 3, 0.1, Pose2::default(), vec![0; 8]).is_err());
    assert!(OccupancyGrid::new(1, 1, f64::NAN, Pose2::default(), vec![0]).is_err());
    let empty = OccupancyGrid::new(0, 0, 0.1, Pose2::default(), vec![]).expect("empty ok");
    assert_eq!(empty.world_to_cell(0.0, 0.0), None);
    assert!(empty.save(&tmp.path().join("e.yaml")).is_err());
}

#[test]
fn modes_follow_map_server_rules() {
    let img = image::DynamicImage::ImageLuma8(
        image::GrayImage::from_raw(4, 1, vec![0, 255, 128, 50]).expect("img"),
    );
    let mut info = MapInfo::from_yaml_str("image: x.pgm\nresolution: 1\norigin: [0,0,0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n", None).expect("info");
    let g = OccupancyGrid::from_image(&img, &info).expect("trinary");
    assert_eq!(g.data(), &[100, 0, -1, 100]);
    info.negate = true;
    assert_eq!(
        OccupancyGrid::from_image(&img, &info).expect("neg").data(),
        &[0, 100, -1, -1],
        "p=50/255 is just above free_thresh 0.196"
    );
    info.negate = false;
    info.mode = MapMode::Scale;
    // 128: p = 127/255 = 0.498 -> (0.498-0.196)/(0.65-0.196)*100 = 66.5 -> 67 (rint, ties even)
    assert_eq!(
        OccupancyGrid::from_image(&img, &info)
            .expect("scale")
            .data(),
        &[100, 0, 67, 100]
    );
    info.mode = MapMode::Raw;
    assert_eq!(
        OccupancyGrid::from_image(&img, &info).expect("raw").data(),
        &[0, -1, -1, 50]
    );
}

#[test]
fn a_greyscale_map_reads_the_same_cells_as_its_rgb_copy_in_every_mode() {
    // 8-bit grey maps are read through a table of the 256 grey levels; the rule per pixel (the
    // RGB image of the same levels) must give the same cells, rows flipped the same way
    let (w, h) = (37u32, 23u32);
    let levels: Vec<u8> = (0..w * h).map(|i| ((i * 97 + i / 7) % 256) as u8).collect();
    let grey =
        image::DynamicImage::ImageLuma8(image::GrayImage::from_raw(w, h, levels).expect("img"));
    let rgb = image::DynamicImage::ImageRgb8(grey.to_rgb8());
    let mut info = MapInfo::from_yaml_str("image: x.pgm\nresolution: 1\norigin: [0,0,0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n", None).expect("info");
    for mode in [MapMode::Trinary, MapMode::Scale, MapMode::Raw] {
        for negate in [false, true] {
            info.mode = mode;
            info.negate = negate;
            let a = OccupancyGrid::from_image(&grey, &info).expect("grey");
            let b = OccupancyGrid::from_image(&rgb, &info).expect("rgb");
            assert_eq!(a.data(), b.data(), "{mode:?}, negate {negate}");
            let kinds: std::collections::BTreeSet<i8> = a.data().iter().copied().collect();
            assert!(
                kinds.len() >= 2,
                "{mode:?}: the levels map to several values"
            );
        }
    }
}

#[test]
fn cell_world_conversions_with_rotated_origin() {
    let g = OccupancyGrid::filled(10, 10, 0.1, Pose2::new(2.0, 3.0, 1.0), 0).expect("grid");
    for cell in [
        Cell { x: 0, y: 0 },
        Cell { x: 9, y: 4 },
        Cell { x: 3, y: 9 },
    ] {
        let p = g.cell_to_world(cell);
        assert_eq!(g.world_to_cell(p.x, p.y), Some(cell));
        assert!(g.contains_world(p.x, p.y));
    }
    let c = g.cell_to_world(Cell { x: 0, y: 0 });
    let (s, co) = 1.0f64.sin_cos();
    assert!(
        (c.x - (2.0 + 0.05 * co - 0.05 * s)).abs() < 1e-12
            && (c.y - (3.0 + 0.05 * s + 0.05 * co)).abs() < 1e-12
    );
    assert!(!g.contains_world(1.9, 2.9));
    assert_eq!(g.world_to_cell(f64::NAN, 0.0), None);
    let mut g = OccupancyGrid::filled(2, 2, 1.0, Pose2::default(), UNKNOWN).expect("grid");
    assert!(!g.is_free(Cell { x: 0, y: 0 }) && !g.is_occupied(Cell { x: 0, y: 0 }));
    assert!(g.set(Cell { x: 1, y: 0 }, OCCUPIED));
    assert!(!g.set(Cell { x: 2, y: 0 }, OCCUPIED));
    assert!(g.is_occupied(Cell { x: 1, y: 0 }));
    assert_eq!(g.data()[1], OCCUPIED, "row-major, lower-left first");
}
