//! The settings one trial runs with: the variant overlay from `bumble.yaml` `variants:` resolved
//! over the defaults (everything on), plus the manifest's memory, VLM and robot settings.
//!
//! The paper's ablations are just overlays: `come` turns long-term memory off,
//! `inner_monologue` turns images (and long-term memory) off, `no_cot` chain-of-thought,
//! `no_som` Set-of-Mark prompting.

use bumble_bundle::Bundle;
use bumble_bundle::model::{MemorySettings, RobotSettings, Variant, VlmSettings};
use serde::Serialize;

/// The resolved flags of a variant (what the journal's `start` line records).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Flags {
    /// Long-term memory lessons are retrieved and shown.
    pub long_term_memory: bool,
    /// Images are attached (`false`: a language scene description instead).
    pub images: bool,
    /// The answer starts with its reasoning.
    pub chain_of_thought: bool,
    /// Images carry marks and the VLM answers with mark ids (`false`: it names objects in words).
    pub set_of_marks: bool,
}

impl Default for Flags {
    fn default() -> Self {
        Self {
            long_term_memory: true,
            images: true,
            chain_of_thought: true,
            set_of_marks: true,
        }
    }
}

impl Flags {
    /// The defaults with a variant's overrides applied.
    pub fn with_variant(variant: &Variant) -> Self {
        let d = Flags::default();
        Flags {
            long_term_memory: variant.long_term_memory.unwrap_or(d.long_term_memory),
            images: variant.images.unwrap_or(d.images),
            chain_of_thought: variant.chain_of_thought.unwrap_or(d.chain_of_thought),
            set_of_marks: variant.set_of_marks.unwrap_or(d.set_of_marks),
        }
    }
}

/// Everything a trial needs to know about how to run, resolved once.
#[derive(Debug, Clone)]
pub struct Settings {
    /// The variant's name.
    pub variant: String,
    /// Its resolved flags.
    pub flags: Flags,
    /// Short- and long-term memory settings from the manifest.
    pub memory: MemorySettings,
    /// VLM request settings from the manifest.
    pub vlm: VlmSettings,
    /// The robot's body (footprint for MoveBase feasibility).
    pub robot: RobotSettings,
}

/// The bundle has no variant of that name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown variant `{name}`; the bundle defines: {known}")]
pub struct UnknownVariant {
    /// The name asked for.
    pub name: String,
    /// The names defined, comma separated.
    pub known: String,
}

impl Settings {
    /// Resolves variant `name` from the bundle's manifest. Long-term memory is on only when both
    /// the variant and `memory.long_term` allow it.
    pub fn resolve(bundle: &Bundle, name: &str) -> Result<Settings, UnknownVariant> {
        let variant = bundle.variant(name).ok_or_else(|| UnknownVariant {
            name: name.to_string(),
            known: if bundle.manifest.variants.is_empty() {
                "bumble".to_string()
            } else {
                bundle
                    .manifest
                    .variants
                    .keys()
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", ")
            },
        })?;
        let mut flags = Flags::with_variant(&variant);
        flags.long_term_memory &= bundle.manifest.memory.long_term;
        Ok(Settings {
            variant: name.to_string(),
            flags,
            memory: bundle.manifest.memory.clone(),
            vlm: bundle.manifest.vlm.clone(),
            robot: bundle.manifest.robot.clone(),
        })
    }

    /// Settings with every flag on and the default manifest (tests, tools).
    pub fn defaults() -> Settings {
        Settings {
            variant: "bumble".into(),
            flags: Flags::default(),
            memory: MemorySettings::default(),
            vlm: VlmSettings::default(),
            robot: RobotSettings::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variant_overrides_only_what_it_names() {
        let v = Variant {
            images: Some(false),
            long_term_memory: Some(false),
            ..Variant::default()
        };
        let f = Flags::with_variant(&v);
        assert_eq!(
            f,
            Flags {
                long_term_memory: false,
                images: false,
                chain_of_thought: true,
                set_of_marks: true
            }
        );
        assert_eq!(Flags::with_variant(&Variant::default()), Flags::default());
    }
}
