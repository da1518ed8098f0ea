//! The Grounded-SAM protocol (`POST /segment`, see `docs/gsam-protocol.md`) answered from the
//! simulator's ground truth of the frame it published last, so `bumble run --robot ros2
//! --perception gsam@http://…` perceives the simulated building as it would a real one; and the
//! OCR protocol (`POST /read`, `docs/ocr-protocol.md`) answered by the simulator's OCR engine on
//! that frame, for `perception.ocr: http://…`. Both answer with what the simulator answers in
//! process, through the protocols' own types, so a frame gives the same words on either path.

use crate::serve::Published;
use bumble_perception::gsam::{SegmentRequest, SegmentResponse, WireSegment, encode_rle};
use bumble_perception::ocr::{ReadRequest, ReadResponse};
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};

/// Something that segments a frame for a query and reads its text (the simulator's ground
/// truth and OCR engine).
pub type Segmenter = Arc<Mutex<dyn bumble_core::Perception + Send>>;

/// Serves `POST /segment` and `POST /read` on `addr` until the process ends (a thread with its
/// own runtime). Returns the bound address.
pub fn start(
    addr: SocketAddr,
    published: Arc<Mutex<Published>>,
    segmenter: Segmenter,
) -> Result<SocketAddr, String> {
    let listener = std::net::TcpListener::bind(addr)
        .map_err(|e| format!("--gsam {addr}: cannot listen: {e}"))?;
    listener.set_nonblocking(true).map_err(|e| e.to_string())?;
    let bound = listener.local_addr().map_err(|e| e.to_string())?;
    std::thread::Builder::new()
        .name("gsam-server".into())
        .spawn(move || {
            let rt = match tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
            {
                Ok(rt) => rt,
                Err(e) => {
                    tracing::error!("gsam server runtime: {e}");
                    return;
                }
            };
            rt.block_on(async move {
                let Ok(listener) = tokio::net::TcpListener::from_std(listener) else {
                    return;
                };
                let (p2, s2) = (published.clone(), segmenter.clone());
                let app = axum::Router::new()
                    .route(
                        "/segment",
                        axum::routing::post(move |axum::Json(req): axum::Json<SegmentRequest>| {
                            let published = published.clone();
                            let segmenter = segmenter.clone();
                            async move { axum::Json(segment(&published, &segmenter, &req)) }
                        }),
                    )
                    .route(
                        "/read",
                        axum::routing::post(move |axum::Json(req): axum::Json<ReadRequest>| {
                            let published = p2.clone();
                            let segmenter = s2.clone();
                            async move { read(&published, &segmenter, &req) }
                        }),
                    );
                let _ = axum::serve(listener, app).await;
            });
        })
        .map_err(|e| e.to_string())?;
    Ok(bound)
}

/// The frame the simulator published last, if any.
fn last_frame(published: &Mutex<Published>) -> Option<bumble_core::Frame> {
    published
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .frame
        .clone()
}

fn segment(
    published: &Arc<Mutex<Published>>,
    segmenter: &Segmenter,
    req: &SegmentRequest,
) -> SegmentResponse {
    let frame = last_frame(published);
    let Some(frame) = frame else {
        return SegmentResponse {
            segments: vec![],
            error: Some("the simulator has published no frame yet".into()),
        };
    };
    let mut seg = segmenter
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    match seg.segments(&frame, &req.query) {
        Ok(segs) => SegmentResponse {
            segments: segs
                .into_iter()
                .map(|s| WireSegment {
                    label: s.label,
                    score: f64::from(s.score),
                    bbox: s.bbox.corners(),
                    mask_rle: Some(encode_rle(&s.mask)),
                })
                .collect(),
            error: None,
        },
        Err(e) => SegmentResponse {
            segments: vec![],
            error: Some(e.to_string()),
        },
    }
}

/// `POST /read`: the OCR engine's readings of the last published frame (400 for a request
/// without a frame, 500 when the simulator has no frame or cannot read it).
fn read(
    published: &Arc<Mutex<Published>>,
    segmenter: &Segmenter,
    req: &ReadRequest,
) -> (axum::http::StatusCode, axum::Json<ReadResponse>) {
    use axum::http::StatusCode;
    let fail = |status: StatusCode, e: String| {
        (
            status,
            axum::Json(ReadResponse {
                texts: vec![],
                error: Some(e),
            }),
        )
    };
    if let Err(e) = req.image() {
        return fail(StatusCode::BAD_REQUEST, e);
    }
    let frame = last_frame(published);
    let Some(frame) = frame else {
        return fail(
            StatusCode::INTERNAL_SERVER_ERROR,
            "the simulator has published no frame yet".into(),
        );
    };
    let mut seg = segmenter
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    match seg.read_text(&frame) {
        Ok(Some(texts)) => (
            StatusCode::OK,
            axum::Json(bumble_perception::ocr::to_response(&texts)),
        ),
        Ok(None) => fail(
            StatusCode::INTERNAL_SERVER_ERROR,
            "this endpoint's perception has no OCR engine".into(),
        ),
        Err(e) => fail(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
    }
}
