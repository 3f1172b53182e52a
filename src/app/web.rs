//! Browser glue: the document title (the web test reads training progress there), the URL
//! hash (shareable settings) and file downloads (checkpoints, .rrd recordings).

use std::sync::atomic::{AtomicBool, Ordering};
use wasm_bindgen::JsCast as _;

static DOWNLOAD_RRD: AtomicBool = AtomicBool::new(false);

/// Asks the app to download its in-page Rerun recording at the next frame, as the
/// "Download .rrd" button does: `window.pgae.download_rrd()` in the page (index.html puts the
/// module's exports on `window.pgae`).
#[wasm_bindgen::prelude::wasm_bindgen]
pub fn download_rrd() {
    DOWNLOAD_RRD.store(true, Ordering::Relaxed);
}

/// Whether [`download_rrd`] was called since the last time this returned true.
pub fn take_download_request() -> bool {
    DOWNLOAD_RRD.swap(false, Ordering::Relaxed)
}

static TRAIN_BOTH: AtomicBool = AtomicBool::new(false);

/// Asks the app to train plain PPO and partial GAE side by side at the next frame, as the
/// compare cell's "Train both" does: `window.pgae.train_both()` in the page.
#[wasm_bindgen::prelude::wasm_bindgen]
pub fn train_both() {
    TRAIN_BOTH.store(true, Ordering::Relaxed);
}

/// Whether [`train_both`] was called since the last time this returned true.
pub fn take_train_both_request() -> bool {
    TRAIN_BOTH.swap(false, Ordering::Relaxed)
}

pub fn set_title(title: &str) {
    if let Some(d) = web_sys::window().and_then(|w| w.document()) {
        d.set_title(title);
    }
}

/// Replaces the URL's hash without adding a history entry.
pub fn set_hash(hash: &str) {
    let Some(w) = web_sys::window() else { return };
    if w.location().hash().ok().as_deref() == Some(&format!("#{hash}")) {
        return;
    }
    if let Ok(h) = w.history() {
        let _ =
            h.replace_state_with_url(&wasm_bindgen::JsValue::NULL, "", Some(&format!("#{hash}")));
    }
}

/// Offers `bytes` as a download named `name`.
pub fn download(bytes: &[u8], name: &str, mime: &str) -> Result<(), String> {
    let err = |e: wasm_bindgen::JsValue| format!("{e:?}");
    let array = js_sys_array(bytes);
    let opts = web_sys::BlobPropertyBag::new();
    opts.set_type(mime);
    let blob = web_sys::Blob::new_with_u8_array_sequence_and_options(&array, &opts).map_err(err)?;
    let url = web_sys::Url::create_object_url_with_blob(&blob).map_err(err)?;
    let document = web_sys::window()
        .and_then(|w| w.document())
        .ok_or("no document")?;
    let a = document
        .create_element("a")
        .map_err(err)?
        .dyn_into::<web_sys::HtmlAnchorElement>()
        .map_err(|_| "not an anchor".to_string())?;
    a.set_href(&url);
    a.set_download(name);
    a.click();
    // Revoked a minute later: revoking at once can cancel the download before it starts.
    let revoke = wasm_bindgen::closure::Closure::once_into_js(move || {
        let _ = web_sys::Url::revoke_object_url(&url);
    });
    if let Some(w) = web_sys::window() {
        let _ =
            w.set_timeout_with_callback_and_timeout_and_arguments_0(revoke.unchecked_ref(), 60_000);
    }
    Ok(())
}

fn js_sys_array(bytes: &[u8]) -> wasm_bindgen::JsValue {
    let u8s = js_sys::Uint8Array::from(bytes);
    let parts = js_sys::Array::new();
    parts.push(&u8s);
    parts.into()
}
