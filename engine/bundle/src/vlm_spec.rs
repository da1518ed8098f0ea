//! The VLM spec of `--vlm` and `defaults.vlm`: which decider answers. It lives in the bundle
//! crate so that lint parses `defaults.vlm` with the very parser `bumble run` uses;
//! `bumble_vlm::VlmSpec` re-exports it.

use std::fmt;
use std::path::PathBuf;

const EXPECTED: &str =
    "expected oracle, openai:MODEL[@URL], anthropic:MODEL, gemini:MODEL, replay:TRACE_DIR";

/// Which decider answers the engine's questions.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum VlmSpec {
    /// The simulator's privileged decider (built by the caller, not by `bumble_vlm::build_provider`).
    Oracle,
    /// OpenAI Chat Completions, or any OpenAI-compatible server when `base_url` is given.
    OpenAi {
        /// Model name as the server knows it (`gpt-4o`, `llama3.2-vision:11b`).
        model: String,
        /// Base URL of an OpenAI-compatible server (`http://127.0.0.1:8000/v1`).
        base_url: Option<String>,
    },
    /// Anthropic Messages API.
    Anthropic {
        /// Model name (`claude-sonnet-4-5`).
        model: String,
    },
    /// Google Gemini `generateContent`.
    Gemini {
        /// Model name (`gemini-2.5-flash`), without the `models/` prefix.
        model: String,
    },
    /// Answers recorded in a trace's `journal.jsonl`, replayed in order.
    Replay {
        /// The trace directory.
        trace_dir: PathBuf,
    },
}

impl VlmSpec {
    /// Parses a spec string; errors say what was expected.
    pub fn parse(spec: &str) -> Result<VlmSpec, String> {
        let spec = spec.trim();
        if spec == "oracle" {
            return Ok(VlmSpec::Oracle);
        }
        let Some((provider, rest)) = spec.split_once(':') else {
            return Err(if spec.is_empty() {
                format!("empty VLM spec: {EXPECTED}")
            } else {
                format!("unknown VLM spec `{spec}`: {EXPECTED}")
            });
        };
        let need = |what: &str| -> Result<String, String> {
            let v = rest.trim();
            if v.is_empty() {
                Err(format!(
                    "VLM spec `{spec}` names no {what}: write {provider}:{}",
                    what.to_uppercase().replace(' ', "_")
                ))
            } else {
                Ok(v.to_string())
            }
        };
        match provider {
            "openai" => {
                let (model, base_url) = match rest.split_once('@') {
                    Some((model, url)) => (model.trim(), Some(url.trim())),
                    None => (rest.trim(), None),
                };
                if model.is_empty() {
                    return Err(format!(
                        "VLM spec `{spec}` names no model: write openai:MODEL or openai:MODEL@URL"
                    ));
                }
                if let Some(url) = base_url
                    && !(url.starts_with("http://") || url.starts_with("https://"))
                {
                    return Err(format!(
                        "VLM spec `{spec}`: base URL `{url}` must start with http:// or https:// \
                         (e.g. openai:{model}@http://127.0.0.1:8000/v1)"
                    ));
                }
                Ok(VlmSpec::OpenAi {
                    model: model.to_string(),
                    base_url: base_url.map(|u| u.trim_end_matches('/').to_string()),
                })
            }
            "anthropic" => Ok(VlmSpec::Anthropic {
                model: need("model")?,
            }),
            "gemini" => {
                let model = need("model")?;
                let model = model.strip_prefix("models/").unwrap_or(&model).to_string();
                Ok(VlmSpec::Gemini { model })
            }
            "replay" => Ok(VlmSpec::Replay {
                trace_dir: PathBuf::from(need("trace dir")?),
            }),
            other => Err(format!("unknown provider `{other}`: {EXPECTED}")),
        }
    }

    /// The provider key of `vlm.providers` in `bumble.yaml` (`openai`, `anthropic`, …).
    pub fn provider_key(&self) -> &'static str {
        match self {
            VlmSpec::Oracle => "oracle",
            VlmSpec::OpenAi { .. } => "openai",
            VlmSpec::Anthropic { .. } => "anthropic",
            VlmSpec::Gemini { .. } => "gemini",
            VlmSpec::Replay { .. } => "replay",
        }
    }
}

impl std::str::FromStr for VlmSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        VlmSpec::parse(s)
    }
}

impl fmt::Display for VlmSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            VlmSpec::Oracle => write!(f, "oracle"),
            VlmSpec::OpenAi {
                model,
                base_url: None,
            } => write!(f, "openai:{model}"),
            VlmSpec::OpenAi {
                model,
                base_url: Some(url),
            } => write!(f, "openai:{model}@{url}"),
            VlmSpec::Anthropic { model } => write!(f, "anthropic:{model}"),
            VlmSpec::Gemini { model } => write!(f, "gemini:{model}"),
            VlmSpec::Replay { trace_dir } => write!(f, "replay:{}", trace_dir.display()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_provider_and_round_trips() {
        for s in [
            "oracle",
            "openai:gpt-4o",
            "openai:llama3.2-vision:11b@http://localhost:11434/v1",
            "anthropic:claude-sonnet-4-5",
            "gemini:gemini-2.5-flash",
            "replay:runs/trial-1",
        ] {
            let spec = VlmSpec::parse(s).expect(s);
            assert_eq!(spec.to_string(), s);
        }
        assert_eq!(
            VlmSpec::parse("openai:qwen@http://127.0.0.1:8000/v1/").expect("parse"),
            VlmSpec::OpenAi {
                model: "qwen".into(),
                base_url: Some("http://127.0.0.1:8000/v1".into())
            }
        );
        assert_eq!(
            VlmSpec::parse("gemini:models/gemini-2.0-flash").expect("parse"),
            VlmSpec::Gemini {
                model: "gemini-2.0-flash".into()
            }
        );
    }

    #[test]
    fn errors_say_what_was_expected() {
        let err = VlmSpec::parse("foo:bar").expect_err("unknown").to_string();
        assert_eq!(
            err,
            "unknown provider `foo`: expected oracle, openai:MODEL[@URL], anthropic:MODEL, \
             gemini:MODEL, replay:TRACE_DIR"
        );
        assert!(
            VlmSpec::parse("gpt-4o")
                .expect_err("no colon")
                .to_string()
                .contains("expected")
        );
        assert!(
            VlmSpec::parse("openai:")
                .expect_err("no model")
                .to_string()
                .contains("no model")
        );
        assert!(
            VlmSpec::parse("anthropic: ")
                .expect_err("no model")
                .to_string()
                .contains("MODEL")
        );
        assert!(
            VlmSpec::parse("openai:m@localhost:8000")
                .expect_err("no scheme")
                .to_string()
                .contains("http://")
        );
        assert!(
            VlmSpec::parse("replay:")
                .expect_err("no dir")
                .to_string()
                .contains("TRACE_DIR")
        );
    }
}
