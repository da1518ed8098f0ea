//! Helpers shared by the provider tests: fast settings, injected keys, a request with images.
#![allow(dead_code)]

use bumble_bundle::model::{ProviderSettings, VlmSettings};
use bumble_core::vlm::{
    ImageMime, ImagePart, Message, Part, Query, Role, VlmError, VlmProvider, VlmRequest,
};
use bumble_vlm::{ProviderContext, VlmSpec, build_provider};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::io::Cursor;
use std::sync::Arc;

/// A key that must never show up in any output.
pub const KEY: &str = "sk-test-SECRET-0123456789abcdef";

/// Settings with tiny backoffs so retry tests stay fast.
pub fn settings() -> VlmSettings {
    VlmSettings {
        max_retries: 2,
        backoff_initial_secs: 0.01,
        backoff_max_secs: 0.05,
        request_timeout_secs: 5.0,
        connect_timeout_secs: 2.0,
        ..Default::default()
    }
}

/// Settings whose `provider` points at `base_url`.
pub fn settings_for(provider: &str, base_url: &str) -> VlmSettings {
    let mut s = settings();
    s.providers.insert(
        provider.into(),
        ProviderSettings {
            base_url: Some(base_url.into()),
            ..Default::default()
        },
    );
    s
}

/// A context whose environment holds only `vars`.
pub fn ctx_with(settings: &VlmSettings, vars: &[(&str, &str)]) -> ProviderContext {
    let vars: BTreeMap<String, String> = vars
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    ProviderContext::new(settings).with_env(move |name| vars.get(name).cloned())
}

/// Builds a provider from a spec string.
pub fn provider(
    spec: &str,
    settings: &VlmSettings,
    ctx: &ProviderContext,
) -> Result<Arc<dyn VlmProvider>, VlmError> {
    build_provider(
        &VlmSpec::parse(spec).map_err(VlmError::Config)?,
        settings,
        ctx,
    )
}

/// An encoded test image.
pub fn image(mime: ImageMime, w: u32, h: u32) -> ImagePart {
    let img = image::RgbImage::from_fn(w, h, |x, y| image::Rgb([(x * 3) as u8, (y * 3) as u8, 7]));
    let format = match mime {
        ImageMime::Png => image::ImageFormat::Png,
        ImageMime::Jpeg => image::ImageFormat::Jpeg,
    };
    let mut out = Vec::new();
    image::DynamicImage::ImageRgb8(img)
        .write_to(&mut Cursor::new(&mut out), format)
        .expect("encode");
    ImagePart {
        mime,
        data: Arc::new(out),
        width_px: w,
        height_px: h,
        trace_path: None,
    }
}

/// The stage-1 answer schema.
pub fn schema() -> Value {
    json!({
        "type": "object",
        "additionalProperties": false,
        "properties": {
            "reasoning": {"type": "string"},
            "subtask": {"type": "string"},
            "skill_name": {"type": "string", "enum": ["goto", "pick", "done"]}
        },
        "required": ["subtask", "skill_name"]
    })
}

/// A stage-1 request: system text, a user message with a PNG and a JPEG, an earlier answer
/// and a re-ask.
pub fn request() -> VlmRequest {
    VlmRequest {
        messages: vec![
            Message::text(Role::System, "You control a mobile robot."),
            Message {
                role: Role::User,
                parts: vec![
                    Part::Text {
                        text: "Current view:".into(),
                    },
                    Part::Image(image(ImageMime::Png, 8, 6)),
                    Part::Image(image(ImageMime::Jpeg, 8, 6)),
                    Part::Text {
                        text: "Pick the next skill.".into(),
                    },
                ],
            },
            Message::text(Role::Assistant, r#"{"skill_name": "fly"}"#),
            Message::text(Role::User, "`fly` is not a skill. Answer again."),
        ],
        schema: schema(),
        schema_name: "stage1".into(),
        temperature: 0.0,
        max_tokens: 256,
        seed: Some(7),
        query: Query::SkillSelection {
            instruction: "bring the mug".into(),
            skills: vec!["goto".into(), "pick".into(), "done".into()],
            step: 3,
        },
    }
}

/// The answer object the fake servers return.
pub fn answer() -> Value {
    json!({"reasoning": "the mug {is} in the kitchen", "subtask": "go to the kitchen", "skill_name": "goto"})
}

/// A fake server on 127.0.0.1 that answers every POST to `path` with `template`.
pub async fn serve(path: &str, template: wiremock::ResponseTemplate) -> wiremock::MockServer {
    let server = wiremock::MockServer::start().await;
    wiremock::Mock::given(wiremock::matchers::method("POST"))
        .and(wiremock::matchers::path(path))
        .respond_with(template)
        .mount(&server)
        .await;
    server
}

/// A provider of `spec` whose base URL is `server` and whose key is in `key_var`; images are
/// sent as they are (`image_format: keep`), so tests see their own bytes.
pub fn keyed_provider(
    provider_name: &str,
    spec: &str,
    key_var: &str,
    server: &wiremock::MockServer,
) -> Arc<dyn VlmProvider> {
    let mut s = settings_for(provider_name, &server.uri());
    s.image_format = "keep".into();
    provider(spec, &s, &ctx_with(&s, &[(key_var, KEY)])).expect("build")
}

/// The JSON body of the n-th request the mock server received.
pub async fn body_of(server: &wiremock::MockServer, n: usize) -> Value {
    let reqs = server.received_requests().await.expect("recording on");
    serde_json::from_slice(&reqs[n].body).expect("request body is JSON")
}

/// How many requests the mock server received.
pub async fn count(server: &wiremock::MockServer) -> usize {
    server
        .received_requests()
        .await
        .expect("recording on")
        .len()
}

/// Asserts the key appears in none of the strings.
pub fn assert_no_key(outputs: &[String]) {
    for o in outputs {
        assert!(!o.contains(KEY), "the API key leaked into: {o}");
    }
}

/// The error of a provider that must not build.
pub fn build_err(spec: &str, settings: &VlmSettings, ctx: &ProviderContext) -> VlmError {
    match provider(spec, settings, ctx) {
        Ok(p) => panic!("`{spec}` built {} but should have failed", p.label()),
        Err(e) => e,
    }
}
