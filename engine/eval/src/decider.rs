//! Deciders an evaluation puts behind the loop's VLM interface, and the shadow that labels them.
//!
//! - [`DeciderSpec`]: `oracle`, `noisy:P[:SEED]`, or any provider spec of `bumble-vlm`.
//! - [`Noisy`]: the privileged oracle answering a uniformly chosen *wrong* valid option with
//!   probability P (a decider of known quality, to test the harness without a network).
//! - [`Shadow`]: wraps the decider under test; before each question reaches it, the
//!   simulator's oracle answers the same question *without acting*, and the pair (what the
//!   oracle would do, what the decider did) is recorded as a [`Label`] — the raw material of
//!   the failure analysis ([`crate::analysis`]). Free-text answers (`no_som`) are labelled by
//!   the mark their words resolve to ([`crate::words`]): the oracle's words and the decider's
//!   agree when they resolve to the same segment.
//! - [`Delayed`]: a decider with a fixed latency per call (benchmarks of concurrency).

use crate::words::FreeText;
use bumble_core::vlm::{Query, VlmError, VlmProvider, VlmRequest, VlmResponse};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Which decider an evaluation uses.
#[derive(Debug, Clone, PartialEq)]
pub enum DeciderSpec {
    /// The simulator's privileged oracle.
    Oracle,
    /// The oracle with a wrong valid answer with probability `p` (seeded).
    Noisy {
        /// Probability of a wrong answer per question.
        p: f64,
        /// Seed of the noise (combined with each trial's seed and id).
        seed: u64,
    },
    /// A provider of `bumble-vlm` (HTTP APIs, replay).
    Provider(bumble_vlm::VlmSpec),
}

impl DeciderSpec {
    /// Parses `oracle`, `noisy:P[:SEED]` or a provider spec.
    pub fn parse(spec: &str) -> Result<DeciderSpec, String> {
        let s = spec.trim();
        if s == "oracle" {
            return Ok(DeciderSpec::Oracle);
        }
        if let Some(rest) = s.strip_prefix("noisy:") {
            let (p, seed) = match rest.split_once(':') {
                Some((p, seed)) => (
                    p,
                    seed.trim().parse::<u64>().map_err(|_| {
                        format!("VLM spec `{s}`: the seed `{seed}` is not a whole number")
                    })?,
                ),
                None => (rest, 0),
            };
            let p: f64 = p
                .trim()
                .parse()
                .map_err(|_| format!("VLM spec `{s}`: write noisy:P[:SEED] with P in [0, 1]"))?;
            if !(0.0..=1.0).contains(&p) {
                return Err(format!(
                    "VLM spec `{s}`: P = {p} is not a probability in [0, 1]"
                ));
            }
            return Ok(DeciderSpec::Noisy { p, seed });
        }
        bumble_vlm::VlmSpec::parse(s)
            .map(DeciderSpec::Provider)
            .map_err(|e| format!("{e} (or noisy:P[:SEED])"))
    }

    /// True when the decider reads simulator ground truth.
    pub fn privileged(&self) -> bool {
        matches!(self, DeciderSpec::Oracle | DeciderSpec::Noisy { .. })
    }
}

/// The answer field a query asks for: `skill_name` or the parameter's name.
pub fn answer_field(query: &Query) -> Option<&str> {
    match query {
        Query::SkillSelection { .. } => Some("skill_name"),
        Query::Parameter { parameter, .. } => Some(parameter.as_str()),
        _ => None,
    }
}

/// The valid options of a query: skill names or candidate ids.
pub fn options(query: &Query) -> Vec<String> {
    match query {
        Query::SkillSelection { skills, .. } => skills.clone(),
        Query::Parameter { candidates, .. } => candidates.iter().map(|c| c.id.clone()).collect(),
        _ => Vec::new(),
    }
}

/// The chosen option of a response (from its parsed JSON, else JSON found in its text).
pub fn chosen(query: &Query, response: &VlmResponse) -> Option<String> {
    let field = answer_field(query)?;
    let json = match &response.json {
        Some(j) => j.clone(),
        None => bumble_vlm::extract_json(&response.text).ok()?,
    };
    json.get(field).and_then(Value::as_str).map(String::from)
}

/// FNV-1a of a string, to derive per-trial seeds that do not depend on scheduling.
pub fn stable_hash(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The oracle with noise: with probability `p` a uniformly chosen wrong valid option. For a
/// free-text question (`no_som`) the valid options are words that name something else in view,
/// which the oracle offers when built with `Oracle::offering_wrong_words`.
pub struct Noisy {
    inner: Arc<dyn VlmProvider>,
    p: f64,
    rng: Mutex<ChaCha8Rng>,
}

impl Noisy {
    /// Wraps `inner` (the oracle); `seed` should combine the spec's seed and the trial's.
    pub fn new(inner: Arc<dyn VlmProvider>, p: f64, seed: u64) -> Self {
        Noisy {
            inner,
            p,
            rng: Mutex::new(ChaCha8Rng::seed_from_u64(seed)),
        }
    }
}

#[async_trait::async_trait]
impl VlmProvider for Noisy {
    fn label(&self) -> String {
        format!("noisy:{} ({})", self.p, self.inner.label())
    }

    fn privileged(&self) -> bool {
        true
    }

    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        let mut resp = self.inner.complete(request).await?;
        let Some(field) = answer_field(&request.query) else {
            return Ok(resp);
        };
        let right = chosen(&request.query, &resp);
        let opts = options(&request.query);
        // a free-text question (`no_som`) has no options: the oracle offers words that name
        // other things in view (`Oracle::offering_wrong_words`)
        let opts = if opts.is_empty() {
            resp.meta
                .get(bumble_sim::oracle::META_WRONG_WORDS)
                .and_then(|w| serde_json::from_str::<Vec<String>>(w).ok())
                .unwrap_or_default()
        } else {
            opts
        };
        let wrong: Vec<String> = opts
            .into_iter()
            .filter(|o| Some(o) != right.as_ref())
            .collect();
        let pick = {
            let mut rng = self
                .rng
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            // draw both numbers every time so the stream does not depend on the options
            let flip = rng.random_bool(self.p);
            let k = rng.random_range(0..usize::MAX);
            (flip && !wrong.is_empty()).then(|| wrong[k % wrong.len()].clone())
        };
        if let Some(w) = pick
            && let Some(Value::Object(map)) = resp.json.as_mut()
        {
            map.insert(field.to_string(), Value::String(w.clone()));
            map.insert(
                "reasoning".into(),
                Value::String(format!("[noisy] a wrong option on purpose: {w}")),
            );
            resp.text = Value::Object(map.clone()).to_string();
            resp.meta.insert("noisy".into(), "wrong".into());
        }
        Ok(resp)
    }
}

/// A decider with a fixed latency per call (benchmarks; a stand-in for a remote model).
pub struct Delayed {
    inner: Arc<dyn VlmProvider>,
    latency: Duration,
}

impl Delayed {
    /// `inner`, answering after `latency`.
    pub fn new(inner: Arc<dyn VlmProvider>, latency: Duration) -> Self {
        Delayed { inner, latency }
    }
}

#[async_trait::async_trait]
impl VlmProvider for Delayed {
    fn label(&self) -> String {
        format!("{} +{} ms", self.inner.label(), self.latency.as_millis())
    }

    fn privileged(&self) -> bool {
        self.inner.privileged()
    }

    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        tokio::time::sleep(self.latency).await;
        let mut r = self.inner.complete(request).await?;
        r.latency_ms = self.latency.as_millis() as u64;
        Ok(r)
    }
}

/// One question of a trial, as the shadow oracle labelled it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Label {
    /// Step.
    pub step: u32,
    /// `skill_selection` or `parameter`.
    pub stage: String,
    /// The parameter (parameter questions).
    pub parameter: Option<String>,
    /// The skill the parameter belongs to (parameter questions).
    pub skill: Option<String>,
    /// The generator of the candidates (parameter questions).
    pub generator: Option<String>,
    /// What the oracle would answer.
    pub expected: Option<String>,
    /// False when no candidate showed what the oracle meant to act on (a perception miss).
    pub expected_found: bool,
    /// What the decider answered (None: no readable answer, or the call failed).
    pub actual: Option<String>,
    /// Whether the decider's answer is one of the valid options.
    pub valid: bool,
    /// Free-text questions (`no_som`): the oracle's words; `expected` is then the mark id the
    /// words resolve to ([`crate::words`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expected_words: Option<String>,
    /// Free-text questions: the decider's words; `actual` is then the mark id they resolve to,
    /// and `valid` says whether they resolve to one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actual_words: Option<String>,
}

impl Label {
    /// The decider agreed with the oracle.
    pub fn agrees(&self) -> bool {
        self.valid && self.actual.is_some() && self.actual == self.expected
    }
}

/// Wraps the decider under test and records, per question, what the oracle would have
/// answered. The oracle only reads the simulator; it never acts. With no oracle (the decider
/// *is* the oracle) the decider's own answers are the labels.
pub struct Shadow {
    inner: Arc<dyn VlmProvider>,
    oracle: Option<Arc<dyn VlmProvider>>,
    labels: Mutex<Vec<Label>>,
    file: Option<Mutex<std::fs::File>>,
    free_text: Option<FreeText>,
}

impl Shadow {
    /// A shadow; labels are also appended to `log` (one JSON line each) when given.
    pub fn new(
        inner: Arc<dyn VlmProvider>,
        oracle: Option<Arc<dyn VlmProvider>>,
        log: Option<&Path>,
    ) -> std::io::Result<Self> {
        let file = match log {
            Some(p) => Some(Mutex::new(
                std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(p)?,
            )),
            None => None,
        };
        Ok(Shadow {
            inner,
            oracle,
            labels: Mutex::new(Vec::new()),
            file,
            free_text: None,
        })
    }

    /// Grades free-text answers (`no_som`) by the segment their words resolve to; without it
    /// a free-text answer is no valid option and never agrees.
    #[must_use]
    pub fn with_free_text(mut self, free_text: FreeText) -> Self {
        self.free_text = Some(free_text);
        self
    }

    /// The labels so far; for each question only its last attempt counts.
    pub fn labels(&self) -> Vec<Label> {
        self.labels
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone()
    }

    fn push(&self, label: Label) {
        if let Some(f) = &self.file
            && let Ok(line) = serde_json::to_string(&label)
        {
            let mut f = f.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            let _ = writeln!(f, "{line}");
        }
        let mut labels = self
            .labels
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        // a re-ask replaces the earlier attempt of the same question
        if let Some(last) = labels.last()
            && last.step == label.step
            && last.stage == label.stage
            && last.parameter == label.parameter
        {
            labels.pop();
        }
        labels.push(label);
    }
}

/// The shadow log of a trial folder.
pub fn shadow_log(trial_dir: &Path) -> PathBuf {
    trial_dir.join("shadow.jsonl")
}

#[async_trait::async_trait]
impl VlmProvider for Shadow {
    fn label(&self) -> String {
        self.inner.label()
    }

    fn privileged(&self) -> bool {
        self.inner.privileged()
    }

    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        let q = &request.query;
        let (stage, step, parameter, skill, generator) = match q {
            Query::SkillSelection { step, .. } => ("skill_selection", *step, None, None, None),
            Query::Parameter {
                step,
                parameter,
                skill,
                generator,
                ..
            } => (
                "parameter",
                *step,
                Some(parameter.clone()),
                Some(skill.clone()),
                Some(generator.clone()),
            ),
            _ => return self.inner.complete(request).await,
        };
        // the oracle answers first: it reads the same simulator state the decider sees
        let expected = match &self.oracle {
            Some(o) => Some(o.complete(request).await),
            None => None,
        };
        let actual = self.inner.complete(request).await;
        let opts = options(q);
        // the oracle says in its meta when nothing in view is what it means to act on
        let found = |r: &VlmResponse| {
            r.meta
                .get(bumble_sim::oracle::META_FOUND)
                .map(String::as_str)
                != Some("false")
        };
        let (expected, expected_found) = match (&expected, &actual) {
            (Some(Ok(r)), _) | (None, Ok(r)) => (chosen(q, r), found(r)),
            (Some(Err(_)), _) | (None, Err(_)) => (None, true),
        };
        let actual_choice = actual.as_ref().ok().and_then(|r| chosen(q, r));
        let valid = actual_choice.as_ref().is_some_and(|a| opts.contains(a));
        let mut label = Label {
            step,
            stage: stage.to_string(),
            parameter,
            skill,
            generator,
            expected,
            expected_found,
            actual: actual_choice,
            valid,
            expected_words: None,
            actual_words: None,
        };
        if let (Some(ft), Query::Parameter { candidates, .. }) = (&self.free_text, q)
            && candidates.is_empty()
        {
            grade_words(ft, &mut label);
        }
        self.push(label);
        actual
    }
}

/// A free-text question's label graded by segments: the words move to `*_words`, `expected`
/// and `actual` become the marks they resolve to. The oracle's words that resolve to nothing
/// mean it found nothing in view to act on (`expected_found` false: a perception miss).
fn grade_words(ft: &FreeText, label: &mut Label) {
    let (Some(skill), Some(parameter)) = (label.skill.clone(), label.parameter.clone()) else {
        return;
    };
    // None: no words to resolve, or the grader could not look (no frame yet)
    let resolve = |words: &Option<String>| {
        words
            .as_ref()
            .and_then(|w| ft.resolve(&skill, &parameter, w).ok())
    };
    let expected = resolve(&label.expected);
    let actual = resolve(&label.actual);
    label.expected_words = label.expected.take();
    label.actual_words = label.actual.take();
    if let Some(r) = &expected {
        label.expected_found &= r.mark.is_some();
    }
    label.expected = expected.and_then(|r| r.mark);
    label.actual = actual.and_then(|r| r.mark);
    label.valid = label.actual.is_some();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs() {
        assert_eq!(DeciderSpec::parse("oracle"), Ok(DeciderSpec::Oracle));
        assert_eq!(
            DeciderSpec::parse("noisy:0.3"),
            Ok(DeciderSpec::Noisy { p: 0.3, seed: 0 })
        );
        assert_eq!(
            DeciderSpec::parse("noisy:0.5:7"),
            Ok(DeciderSpec::Noisy { p: 0.5, seed: 7 })
        );
        assert!(DeciderSpec::parse("noisy:1.5").is_err());
        assert!(DeciderSpec::parse("noisy:x").is_err());
        assert!(matches!(
            DeciderSpec::parse("openai:gpt-4o"),
            Ok(DeciderSpec::Provider(_))
        ));
        assert!(DeciderSpec::parse("what").is_err());
    }
}
