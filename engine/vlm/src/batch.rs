//! Batch calls for work that does not depend on the model's answers (the offline skill
//! dataset, `memory collect`): the same request bodies a synchronous call would POST go
//! through the provider's batch API at the batch price (half, for OpenAI and Anthropic),
//! and come back as ordinary [`VlmResponse`]s with `usage.batch` set. The provider-specific
//! protocol is its dialect's [`BatchApi`] (`providers/`); this file is the transport (key,
//! headers, multipart upload) and the client the evaluation drives: submit, poll, read.

use crate::context::{ProviderContext, build_http};
use crate::dialect::{BatchApi, BatchTransport, Remote, Submitted, Upload};
use crate::http::HttpProvider;
use crate::spec::VlmSpec;
use async_trait::async_trait;
use bumble_bundle::model::VlmSettings;
use bumble_core::vlm::{Billed, VlmError, VlmRequest, VlmResponse};
use std::collections::BTreeMap;

pub use crate::dialect::{BatchLimits, BatchState, BatchStatus};

/// One question of a batch, under an id unique in the batch.
#[derive(Debug, Clone)]
pub struct BatchItem {
    /// The id its result comes back under (`[A-Za-z0-9_-]{1,64}`).
    pub custom_id: String,
    /// The question.
    pub request: VlmRequest,
}

/// A provider's batch API for one spec.
pub struct BatchClient {
    http: HttpProvider,
    api: &'static dyn BatchApi,
}

impl std::fmt::Debug for BatchClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BatchClient")
            .field("http", &self.http)
            .finish()
    }
}

impl BatchClient {
    /// Where this client's batch calls go, made through `t`.
    fn remote<'a>(&'a self, t: &'a Transport<'_>) -> Remote<'a> {
        Remote {
            t,
            endpoint: &self.http.endpoint,
        }
    }

    /// The batch API of the HTTP provider `spec` names; an error when that provider has none
    /// bumble speaks (or the spec is not an HTTP provider).
    pub fn new(
        spec: &VlmSpec,
        settings: &VlmSettings,
        ctx: &ProviderContext,
    ) -> Result<BatchClient, VlmError> {
        let http = build_http(spec, settings, ctx)?;
        let api = http.dialect.batch().ok_or_else(|| {
            VlmError::Config(format!(
                "{spec}: bumble speaks no batch API of `{}`; run without --batch",
                http.dialect.name()
            ))
        })?;
        Ok(BatchClient { http, api })
    }

    /// The provider's label (`openai:gpt-4o`).
    pub fn label(&self) -> String {
        self.http.label.clone()
    }

    fn error(&self, message: String) -> VlmError {
        VlmError::Exhausted {
            provider: self.http.provider_name.clone(),
            attempts: 1,
            last: format!("batch: {}", self.http.redacted(&message)),
            discarded: Box::default(),
        }
    }

    /// The largest batch the provider takes.
    pub fn limits(&self) -> BatchLimits {
        self.api.limits()
    }

    /// The model the requests go to.
    pub fn model(&self) -> &str {
        &self.http.model
    }

    /// Splits `items` into batches within the provider's limits (lines and request bytes),
    /// in order. A single request larger than the byte limit is an error naming it.
    pub fn split(&self, items: Vec<BatchItem>) -> Result<Vec<Vec<BatchItem>>, VlmError> {
        let limits = self.api.limits();
        let mut out: Vec<Vec<BatchItem>> = Vec::new();
        let (mut lines, mut bytes) = (0usize, 0usize);
        for item in items {
            let (_headers, body) = self.http.wire_request(&item.request)?;
            let n = body.len() + item.custom_id.len() + 64;
            if n > limits.max_bytes {
                return Err(VlmError::Config(format!(
                    "batch item {} is {n} bytes, more than one {} batch takes ({} bytes)",
                    item.custom_id,
                    self.http.dialect.name(),
                    limits.max_bytes
                )));
            }
            if out.is_empty() || lines + 1 > limits.max_lines || bytes + n > limits.max_bytes {
                out.push(Vec::new());
                (lines, bytes) = (0, 0);
            }
            lines += 1;
            bytes += n;
            if let Some(last) = out.last_mut() {
                last.push(item);
            }
        }
        Ok(out)
    }

    /// Submits the items as one batch, in the order of their custom ids (what
    /// [`BatchClient::results_of`] is given back); the provider's batch id. Nothing is sent
    /// for an empty list (an error).
    pub async fn submit(&self, items: &[BatchItem]) -> Result<String, VlmError> {
        if items.is_empty() {
            return Err(VlmError::Config("a batch needs at least one item".into()));
        }
        let mut sorted: Vec<&BatchItem> = items.iter().collect();
        sorted.sort_by(|a, b| a.custom_id.cmp(&b.custom_id));
        let mut lines = Vec::with_capacity(items.len());
        for item in sorted {
            let (_headers, body) = self.http.wire_request(&item.request)?;
            lines.push((item.custom_id.clone(), body));
        }
        let t = Transport { http: &self.http };
        self.api
            .submit(self.remote(&t), &lines)
            .await
            .map_err(|e| self.error(e))
    }

    /// How far batch `id` is.
    pub async fn poll(&self, id: &str) -> Result<BatchStatus, VlmError> {
        let t = Transport { http: &self.http };
        self.api
            .poll(self.remote(&t), id)
            .await
            .map_err(|e| self.error(e))
    }

    /// The result of every line of batch `id` that has one, by custom id: the answer (its
    /// usage marked `batch`), or the line's failure — a billed answer that cannot be used
    /// carries its usage like a synchronous one. `max_tokens` is the limit the requests
    /// were sent with (for the message of an answer cut off at it).
    pub async fn results(
        &self,
        id: &str,
        max_tokens: u32,
    ) -> Result<BTreeMap<String, Result<VlmResponse, VlmError>>, VlmError> {
        self.results_of(id, max_tokens, &[]).await
    }

    /// [`BatchClient::results`], given the batch's custom ids (in any order): an API that
    /// answers lines by position only (Gemini's inline responses when they carry no key) is
    /// matched up through them.
    pub async fn results_of(
        &self,
        id: &str,
        max_tokens: u32,
        custom_ids: &[String],
    ) -> Result<BTreeMap<String, Result<VlmResponse, VlmError>>, VlmError> {
        let t = Transport { http: &self.http };
        let mut ids = custom_ids.to_vec();
        ids.sort();
        let lines = self
            .api
            .results(
                self.remote(&t),
                Submitted {
                    id,
                    custom_ids: &ids,
                },
            )
            .await
            .map_err(|e| self.error(e))?;
        let mode = self.http.mode();
        Ok(lines
            .into_iter()
            .map(|(custom_id, line)| {
                let result = match line {
                    Ok(body) => match self.http.answer(&body, max_tokens, mode) {
                        Ok(mut r) => {
                            r.usage.batch = true;
                            r.meta.insert("batch_id".into(), id.to_string());
                            Ok(r)
                        }
                        Err(mut f) => {
                            f.usage.batch = true;
                            let model = f.model.unwrap_or_else(|| self.http.model.clone());
                            let message = self.http.redacted(&f.message);
                            if f.transient {
                                // A broken line is reported (and may be asked again
                                // synchronously); what it billed is counted.
                                Err(VlmError::Exhausted {
                                    provider: self.http.provider_name.clone(),
                                    attempts: 1,
                                    last: format!("batch line {custom_id}: {message}"),
                                    discarded: if f.usage.billed() {
                                        vec![Billed {
                                            model,
                                            usage: f.usage,
                                            why: format!("batch line: {message}"),
                                        }]
                                        .into()
                                    } else {
                                        Box::default()
                                    },
                                })
                            } else {
                                Err(VlmError::BadResponse {
                                    provider: self.http.provider_name.clone(),
                                    message,
                                    model,
                                    usage: Box::new(f.usage),
                                    discarded: Box::default(),
                                })
                            }
                        }
                    },
                    Err(e) => Err(self.error(format!("line {custom_id}: {e}"))),
                };
                (custom_id, result)
            })
            .collect())
    }
}

struct Transport<'a> {
    http: &'a HttpProvider,
}

impl Transport<'_> {
    async fn send(&self, request: reqwest::RequestBuilder) -> Result<(u16, String), String> {
        let response = tokio::select! {
            biased;
            _ = self.http.cancel.cancelled() => return Err("cancelled".into()),
            r = request.send() => r.map_err(|e| format!("request failed: {e}"))?,
        };
        let status = response.status().as_u16();
        let body = response
            .text()
            .await
            .map_err(|e| format!("the connection broke while reading: {e}"))?;
        Ok((status, self.http.redacted(&body)))
    }

    fn headers(&self) -> Result<reqwest::header::HeaderMap, String> {
        self.http.plain_headers().map_err(|e| e.to_string())
    }
}

#[async_trait]
impl BatchTransport for Transport<'_> {
    async fn post_json(&self, url: &str, body: Vec<u8>) -> Result<(u16, String), String> {
        let request = self
            .http
            .client
            .post(url)
            .headers(self.headers()?)
            .body(body);
        self.send(request).await
    }

    async fn post_file(&self, url: &str, form: Upload<'_>) -> Result<(u16, String), String> {
        let Upload {
            fields,
            file_name,
            file,
        } = form;
        // multipart/form-data written by hand (RFC 7578): the fields, then the file part.
        let boundary = format!("bumble-{:016x}", rand::random::<u64>());
        let mut body = Vec::with_capacity(file.len() + 512);
        for (name, value) in fields {
            body.extend_from_slice(
                format!(
                    "--{boundary}\r\nContent-Disposition: form-data; name=\"{name}\"\r\n\r\n{value}\r\n"
                )
                .as_bytes(),
            );
        }
        body.extend_from_slice(
            format!(
                "--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"{file_name}\"\r\nContent-Type: application/jsonl\r\n\r\n"
            )
            .as_bytes(),
        );
        body.extend_from_slice(&file);
        body.extend_from_slice(format!("\r\n--{boundary}--\r\n").as_bytes());
        let mut headers = self.headers()?;
        let content_type = format!("multipart/form-data; boundary={boundary}");
        headers.insert(
            reqwest::header::CONTENT_TYPE,
            reqwest::header::HeaderValue::from_str(&content_type).map_err(|e| e.to_string())?,
        );
        let request = self.http.client.post(url).headers(headers).body(body);
        self.send(request).await
    }

    async fn get(&self, url: &str) -> Result<(u16, String), String> {
        let mut headers = self.headers()?;
        headers.remove(reqwest::header::CONTENT_TYPE);
        self.send(self.http.client.get(url).headers(headers)).await
    }
}
