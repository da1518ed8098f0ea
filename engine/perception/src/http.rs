//! The transport both perception servers' clients share ([`crate::gsam::GsamClient`],
//! [`crate::ocr::OcrClient`]): one JSON `POST` endpoint, answered with a JSON body that may
//! carry an `error`.
//!
//! [`bumble_core::Perception`] is a synchronous trait but reqwest here is async. A client owns
//! one helper thread with its own current-thread tokio runtime and reqwest client; calls are
//! handed to it over a channel and the caller blocks on the reply. That works the same from a
//! plain thread, from a current-thread runtime (whose only thread would deadlock on a nested
//! `block_on`) and from a multi-thread runtime, where the wait is wrapped in
//! `tokio::task::block_in_place` so the runtime moves its other tasks off the blocked worker.
//! One long-lived runtime also keeps reqwest's connection pool valid across calls (connections
//! die with the runtime that made them).

use serde::Serialize;
use serde::de::DeserializeOwned;
use std::sync::mpsc;
use std::time::Duration;

/// A response body that may say it failed (`{"error": "…"}`).
pub(crate) trait WireError {
    /// The server's error message, if it sent one.
    fn error(&self) -> Option<&str>;
}

struct Job<Req, Resp> {
    body: Req,
    reply: mpsc::Sender<Result<Resp, String>>,
}

/// The helper thread of one client, posting to one URL.
pub(crate) struct Worker<Req, Resp> {
    jobs: Option<mpsc::Sender<Job<Req, Resp>>>,
    thread: Option<std::thread::JoinHandle<()>>,
    /// How long a caller waits for the thread at most (reqwest's own timeouts come first).
    limit: Duration,
}

/// Checks a timeout setting: a positive, finite number of seconds.
pub(crate) fn secs(v: f64, what: &str) -> Result<Duration, String> {
    if v.is_finite() && v > 0.0 && v < 1e6 {
        Ok(Duration::from_secs_f64(v))
    } else {
        Err(format!(
            "{what} must be a positive number of seconds, got {v}"
        ))
    }
}

/// Checks a server's base URL (http or https) and drops a trailing `/`.
pub(crate) fn base_url(url: &str) -> Result<String, (String, String)> {
    let base = url.trim_end_matches('/').to_string();
    let parsed =
        reqwest::Url::parse(&base).map_err(|e| (base.clone(), format!("not a URL: {e}")))?;
    if !matches!(parsed.scheme(), "http" | "https") {
        return Err((
            base,
            format!("scheme must be http or https, not `{}`", parsed.scheme()),
        ));
    }
    Ok(base)
}

impl<Req, Resp> Worker<Req, Resp>
where
    Req: Serialize + Send + 'static,
    Resp: DeserializeOwned + WireError + Send + 'static,
{
    /// Starts the helper thread `name` posting to `url` with these timeouts. The error says
    /// what could not be built.
    pub(crate) fn start(
        url: String,
        connect_timeout_secs: f64,
        request_timeout_secs: f64,
        name: &str,
    ) -> Result<Self, String> {
        let connect = secs(connect_timeout_secs, "connect timeout")?;
        let request = secs(request_timeout_secs, "request timeout")?;
        let http = reqwest::Client::builder()
            .connect_timeout(connect)
            .timeout(request)
            .build()
            .map_err(|e| format!("cannot build the HTTP client: {e}"))?;
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| format!("cannot start the client runtime: {e}"))?;
        let (tx, rx) = mpsc::channel::<Job<Req, Resp>>();
        let thread = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || {
                while let Ok(job) = rx.recv() {
                    let answer = rt.block_on(post(&http, &url, &job.body));
                    // the caller may have given up waiting: nobody to tell
                    job.reply.send(answer).ok();
                }
            })
            .map_err(|e| format!("cannot start the client thread: {e}"))?;
        Ok(Worker {
            jobs: Some(tx),
            thread: Some(thread),
            limit: connect + request + Duration::from_secs(5),
        })
    }

    /// Posts `body` and waits for the answer (from any thread or runtime).
    pub(crate) fn call(&self, body: Req) -> Result<Resp, String> {
        let jobs = self.jobs.as_ref().ok_or("client is shut down")?;
        let (tx, rx) = mpsc::channel();
        jobs.send(Job { body, reply: tx })
            .map_err(|_| "client thread has stopped".to_string())?;
        // reqwest enforces the request timeout; this bound only guards against a stuck thread
        let wait = || rx.recv_timeout(self.limit);
        let got = match tokio::runtime::Handle::try_current() {
            Ok(h) if h.runtime_flavor() == tokio::runtime::RuntimeFlavor::MultiThread => {
                tokio::task::block_in_place(wait)
            }
            _ => wait(),
        };
        match got {
            Ok(r) => r,
            Err(_) => Err(format!(
                "no answer within {:.0} s",
                self.limit.as_secs_f64()
            )),
        }
    }
}

impl<Req, Resp> Drop for Worker<Req, Resp> {
    fn drop(&mut self) {
        self.jobs = None; // closes the channel: the worker's loop ends
        if let Some(t) = self.thread.take() {
            // a worker that panicked has nothing left to clean up
            t.join().ok();
        }
    }
}

async fn post<Req: Serialize, Resp: DeserializeOwned + WireError>(
    http: &reqwest::Client,
    url: &str,
    body: &Req,
) -> Result<Resp, String> {
    let resp = http.post(url).json(body).send().await.map_err(|e| {
        if e.is_timeout() {
            format!("timed out: {e}")
        } else if e.is_connect() {
            format!("cannot connect (is the server running?): {e}")
        } else {
            format!("request failed: {e}")
        }
    })?;
    let status = resp.status();
    let bytes = resp
        .bytes()
        .await
        .map_err(|e| format!("reading the response failed: {e}"))?;
    let parsed: Result<Resp, _> = serde_json::from_slice(&bytes);
    if !status.is_success() {
        let detail = match parsed.as_ref().ok().and_then(|r| r.error()) {
            Some(m) => m.to_string(),
            None => String::from_utf8_lossy(&bytes[..bytes.len().min(300)]).into_owned(),
        };
        return Err(format!("server error (HTTP {}): {detail}", status.as_u16()));
    }
    match parsed {
        Ok(r) => match r.error() {
            Some(m) => Err(format!("server error: {m}")),
            None => Ok(r),
        },
        Err(e) => Err(format!(
            "response is not the documented JSON ({e}): {}",
            String::from_utf8_lossy(&bytes[..bytes.len().min(200)])
        )),
    }
}
