mod common;
use bumble_core::RobotBackend;

#[test]
fn fixture_loads_and_renders() {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle(dir.path());
    let mut set = bumble_sim::SimSet::for_task(&bundle, "t1_soda", 1, Default::default()).expect("sim");
    let obs = set.backend.observe().expect("observe");
    let img = image::RgbImage::from_raw(obs.frame.width, obs.frame.height, obs.frame.rgb.to_vec()).expect("img");
    img.save("/tmp/sim_smoke.png").expect("save");
    let paths = bumble_sim::render_landmark_images(&bundle, "t1").expect("landmarks");
    for p in paths {
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        std::fs::copy(&p, format!("/tmp/sim_lm_{name}")).unwrap();
    }
}
