//! `bumble memory add`: turn a flagged mistake in a trace into a long-term memory entry.

use std::path::Path;
use std::process::ExitCode;

/// Adds an entry; asks the VLM for the lesson when none is given.
#[allow(clippy::too_many_arguments)]
pub fn add(
    bundle: &Path,
    trace: &Path,
    step: u32,
    correct: &str,
    lesson: Option<String>,
    stage: Option<String>,
    parameter: Option<String>,
    vlm: Option<String>,
) -> anyhow::Result<ExitCode> {
    let b = super::load_bundle(bundle)?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let provider = match (
        &lesson,
        vlm.unwrap_or_else(|| b.manifest.defaults.vlm.clone()),
    ) {
        (Some(_), _) => None,
        (None, spec) if spec == "oracle" => anyhow::bail!(
            "the oracle cannot write lessons: give --lesson TEXT or --vlm openai:MODEL (or another provider)"
        ),
        (None, spec) => {
            let s = bumble_vlm::VlmSpec::parse(&spec).map_err(|e| anyhow::anyhow!("{e}"))?;
            let ctx = bumble_vlm::ProviderContext::new(&b.manifest.vlm);
            Some(
                bumble_vlm::build_provider(&s, &b.manifest.vlm, &ctx)
                    .map_err(|e| anyhow::anyhow!("{e}"))?,
            )
        }
    };
    let opts = bumble_memory::add::AddOptions {
        step,
        correct: correct.to_string(),
        lesson,
        stage,
        parameter,
    };
    let path = runtime
        .block_on(bumble_memory::add::add_from_trace_with(
            &b, trace, &opts, provider,
        ))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    println!("wrote {}", path.display());
    Ok(ExitCode::SUCCESS)
}
