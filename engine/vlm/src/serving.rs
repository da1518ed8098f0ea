//! The server's side of the dialects, for the local test server (feature `test-server`):
//! the trait each provider file implements beside its [`crate::dialect::Dialect`], and the
//! helpers they share to read images and write answers.

use base64::Engine as _;
use bumble_core::vlm::{ImageMime, ImagePart, VlmRequest, VlmResponse};
use serde_json::Value;
use std::sync::Arc;

/// The server's side of one dialect: where it listens, how it reads the client's request
/// back and how it writes an answer or an error the way that provider does.
pub(crate) trait ServerSide: Send + Sync {
    /// The paths it serves (axum syntax: `/v1beta/models/{model}`).
    fn routes(&self) -> &'static [&'static str];
    /// The request as the engine wrote it (messages, schema, limits), and the model named.
    fn read_request(&self, path: &str, body: &Value) -> Result<(VlmRequest, String), String>;
    /// `answer` in this dialect's response shape; `n` numbers the answers of this server.
    fn write_answer(&self, answer: &VlmResponse, model: &str, structured: bool, n: u64) -> Value;
    /// An error body in this dialect's shape.
    fn write_error(&self, status: u16, message: &str, kind: &str) -> Value;
}

/// The answer's text as a provider would write it: its JSON when it has no text.
pub(crate) fn answer_text(answer: &VlmResponse) -> String {
    match (&answer.json, answer.text.trim().is_empty()) {
        (Some(json), true) => json.to_string(),
        _ => answer.text.clone(),
    }
}

pub(crate) fn unix_secs() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

pub(crate) fn image_from_data_url(url: &str) -> Result<ImagePart, String> {
    let rest = url
        .strip_prefix("data:")
        .ok_or("image_url is not a data: URL")?;
    let (_mime, data) = rest
        .split_once(";base64,")
        .ok_or("image_url is not base64")?;
    image_from_base64(data)
}

pub(crate) fn image_from_base64(data: &str) -> Result<ImagePart, String> {
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(data)
        .map_err(|e| format!("image is not base64: {e}"))?;
    let mime = ImageMime::sniff(&bytes).ok_or("image is neither PNG nor JPEG")?;
    let (width_px, height_px) = image::ImageReader::new(std::io::Cursor::new(&bytes))
        .with_guessed_format()
        .map_err(|e| e.to_string())?
        .into_dimensions()
        .map_err(|e| format!("cannot read the image: {e}"))?;
    Ok(ImagePart {
        mime,
        data: Arc::new(bytes),
        width_px,
        height_px,
        trace_path: None,
    })
}

pub(crate) fn max_tokens(v: Option<&Value>) -> u32 {
    v.and_then(Value::as_u64)
        .map_or(1024, |v| v.min(u64::from(u32::MAX)) as u32)
}

/// A listener on `127.0.0.1:<free port>` and its address, for the local test servers.
/// Binding the loopback interface cannot fail for lack of a free port in practice; if it
/// does, there is nothing a test could do but stop.
pub(crate) async fn loopback_listener() -> (tokio::net::TcpListener, std::net::SocketAddr) {
    #[allow(clippy::expect_used)]
    let listener = tokio::net::TcpListener::bind(("127.0.0.1", 0))
        .await
        .expect("bind 127.0.0.1:0");
    #[allow(clippy::expect_used)]
    let addr = listener.local_addr().expect("local address");
    (listener, addr)
}

/// Serves `app` on `listener` in a task (abort it to stop the server); `what` names the
/// server in the warning when it stops by itself.
pub(crate) fn spawn_server(
    listener: tokio::net::TcpListener,
    app: axum::Router,
    what: &'static str,
) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        if let Err(e) = axum::serve(listener, app).await {
            tracing::warn!("{what} stopped: {e}");
        }
    })
}
