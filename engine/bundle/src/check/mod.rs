//! Phase 2 of loading: cross-reference checks over everything phase 1 parsed — names that must
//! be unique, references between skills, templates, generators, primitives, maps, landmarks,
//! edges, elevators, scenes, tasks and memory — plus the warnings (unused templates, landmarks
//! without edges, skills no task could use). One file per kind of config; each reports into the
//! same list, with the helpers of [`crate::diag`].

use crate::diag::pos;
use crate::diag::{Diagnostic, Sources, Unique, codes};
use crate::fsio::Root;
use crate::load::Parsed;
use buildings::check_building;
use manifest::{check_manifest, check_memory, check_ros2};
use skills::{check_skill_usability, check_skills};
use suites::check_suites;
use templates::check_templates;
use wording::check_wording;

mod buildings;
mod manifest;
mod scenes;
mod skills;
mod suites;
mod templates;
mod wording;

pub use templates::{included_templates, template_stages};

/// Runs every phase-2 check.
pub fn check(
    root: &Root,
    parsed: &Parsed,
    options: &crate::LintOptions<'_>,
    sources: &mut Sources,
    diags: &mut Vec<Diagnostic>,
) {
    check_skills(parsed, sources, diags);
    check_templates(parsed, diags);
    let robot = parsed
        .manifest
        .as_ref()
        .map(|m| m.value.robot.clone())
        .unwrap_or_default();
    let mut buildings = Unique::new(
        codes::DUPLICATE_BUILDING,
        "building name",
        "building names must be unique",
    );
    let mut tasks = Unique::new(
        codes::DUPLICATE_TASK,
        "task id",
        "task ids must be unique in the bundle",
    );
    for bf in &parsed.buildings {
        if let Some(b) = &bf.building {
            let name = &b.value.name;
            diags.extend(buildings.see(&name.value, &b.file, pos(name)));
        }
        check_building(root, bf, &robot, sources, diags);
        for t in &bf.tasks {
            diags.extend(tasks.see(&t.value.id.value, &t.file, pos(&t.value.id)));
        }
    }
    check_memory(root, parsed, sources, diags);
    check_suites(parsed, diags);
    check_manifest(parsed, options.providers, sources, diags);
    check_ros2(parsed, sources, diags);
    check_skill_usability(parsed, diags);
    check_wording(parsed, sources, diags);
}
