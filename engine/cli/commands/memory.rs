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
    format: crate::cli::Format,
) -> anyhow::Result<ExitCode> {
    crate::term::human_to_stderr(format == crate::cli::Format::Json);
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
            bumble_vlm::register_configured_secrets(&b.manifest.vlm, &ctx);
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
    crate::term::out(&format!("wrote {}", path.display()));
    if format == crate::cli::Format::Json {
        crate::term::json(&serde_json::json!({
            "entry": path.display().to_string(),
            "image": path.with_extension("png").display().to_string(),
            "step": step,
            "correct": correct,
        }));
    }
    Ok(ExitCode::SUCCESS)
}
