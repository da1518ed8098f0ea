//! The OCR stage of a run (`perception.ocr` in bumble.yaml), put beside its perception: the
//! simulator's OCR engine or an OCR server's client (docs/ocr-protocol.md). With the stage off
//! the perception is returned as it is.

use bumble_bundle::Bundle;
use bumble_bundle::model::OcrSource;
use bumble_core::Perception;

/// `perception` with the bundle's OCR stage. `sim` is the simulator the run is on (None on a
/// robot); `own` says `perception` is that simulator's own (which reads text itself when the
/// bundle says `sim`).
pub fn attach<'a>(
    bundle: &Bundle,
    perception: Box<dyn Perception + 'a>,
    sim: Option<&bumble_sim::SimHandle>,
    own: bool,
) -> anyhow::Result<Box<dyn Perception + 'a>> {
    let settings = &bundle.manifest.perception;
    let source = settings
        .ocr_source()
        .map_err(|e| anyhow::anyhow!("bumble.yaml: {e}"))?;
    Ok(match source {
        OcrSource::Off => perception,
        OcrSource::Sim if own => perception,
        OcrSource::Sim => match sim {
            Some(h) => Box::new(bumble_perception::WithOcr::new(
                perception,
                bumble_sim::SimOcr::new(h.clone()),
            )),
            None => anyhow::bail!(
                "bumble.yaml: perception.ocr `sim` reads the simulator's frames; on a robot give \
                 the URL of an OCR server (`bumble sim serve --gsam ADDR` answers one at ADDR)"
            ),
        },
        OcrSource::Http(url) => {
            let client = bumble_perception::OcrClient::new(
                &url,
                bumble_perception::ocr::OcrOptions {
                    min_score: settings.ocr_min_score,
                    ..Default::default()
                },
            )
            .map_err(|e| anyhow::anyhow!("bumble.yaml: perception.ocr: {e}"))?;
            Box::new(bumble_perception::WithOcr::new(perception, client))
        }
    })
}
