//! A small Chrome DevTools Protocol client for the browser test: Chromium headless, one websocket
//! to the browser, commands matched to their replies by id, every event kept for the test to read.
//! It replaces `headless_chrome`, whose build pulled a TLS stack (rustls, aws-lc-sys) and a
//! generated protocol crate into every cold test build for the seven commands this test sends.

use base64::Engine as _;
use serde_json::{Value, json};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tungstenite::{Message, WebSocket};

/// How long a command, a page load or the browser's start may take.
const TIMEOUT: Duration = Duration::from_secs(60);

/// Flags for a closed network: without the background networking ones Chromium keeps trying
/// hosts this network refuses; as root it needs `--no-sandbox`.
const FLAGS: [&str; 12] = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--disable-component-update",
    "--disable-background-networking",
    "--disable-sync",
    "--disable-extensions",
    "--disable-default-apps",
    "--no-default-browser-check",
    "--no-first-run",
    "--remote-debugging-port=0",
];

pub struct Browser {
    child: Child,
    ws: WebSocket<TcpStream>,
    next_id: u64,
    events: Vec<Value>,
}

/// A page target and the flat session that talks to it.
pub struct Tab {
    target: String,
    session: String,
}

impl Browser {
    /// Starts `exe` with a fresh profile in `profile` and connects to its DevTools endpoint, which
    /// Chromium announces in `<profile>/DevToolsActivePort` (port, then path).
    pub fn launch(exe: &Path, profile: &Path, window: (u32, u32)) -> Result<Self, String> {
        std::fs::create_dir_all(profile).map_err(|e| format!("{}: {e}", profile.display()))?;
        let announced = profile.join("DevToolsActivePort");
        let _ = std::fs::remove_file(&announced);
        let mut child = Command::new(exe)
            .args(FLAGS)
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg(format!("--window-size={},{}", window.0, window.1))
            .arg("about:blank")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| format!("cannot start {}: {e}", exe.display()))?;
        let (port, path) = match wait_for_endpoint(&mut child, &announced) {
            Ok(endpoint) => endpoint,
            Err(e) => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(e);
            }
        };
        let stream = TcpStream::connect(("127.0.0.1", port)).map_err(|e| format!("DevTools port {port}: {e}"))?;
        // A handshake that gets no answer fails instead of hanging.
        stream.set_read_timeout(Some(TIMEOUT)).map_err(|e| e.to_string())?;
        let (ws, _) = tungstenite::client(format!("ws://127.0.0.1:{port}{path}"), stream)
            .map_err(|e| format!("DevTools handshake: {e}"))?;
        // Short reads, so that waiting for a reply can keep to its deadline.
        ws.get_ref().set_read_timeout(Some(Duration::from_millis(50))).map_err(|e| e.to_string())?;
        Ok(Self { child, ws, next_id: 0, events: Vec::new() })
    }

    /// Sends a command (to a page's session, or to the browser) and returns its result; events
    /// that arrive meanwhile are kept.
    pub fn call(&mut self, tab: Option<&Tab>, method: &str, params: Value) -> Result<Value, String> {
        self.next_id += 1;
        let id = self.next_id;
        let mut message = json!({ "id": id, "method": method, "params": params });
        if let Some(tab) = tab {
            message["sessionId"] = json!(tab.session);
        }
        self.ws.send(Message::text(message.to_string())).map_err(|e| format!("{method}: {e}"))?;
        let deadline = Instant::now() + TIMEOUT;
        loop {
            let Some(reply) = self.read_until(deadline)? else {
                return Err(format!("{method}: no reply within {TIMEOUT:?}"));
            };
            if reply["id"].as_u64() == Some(id) {
                if let Some(error) = reply.get("error") {
                    return Err(format!("{method}: {error}"));
                }
                return Ok(reply["result"].clone());
            }
        }
    }

    /// One message that is not an event (events are kept), or `None` at the deadline.
    fn read_until(&mut self, deadline: Instant) -> Result<Option<Value>, String> {
        while Instant::now() < deadline {
            match self.ws.read() {
                Ok(Message::Text(text)) => {
                    let value: Value = serde_json::from_str(text.as_str()).map_err(|e| format!("DevTools sent {e}"))?;
                    if value.get("method").is_some() {
                        self.events.push(value);
                    } else {
                        return Ok(Some(value));
                    }
                }
                Ok(_) => {}
                Err(tungstenite::Error::Io(e))
                    if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
                Err(e) => return Err(format!("DevTools connection: {e}")),
            }
        }
        Ok(None)
    }

    /// Keeps reading events for `duration` (errors arrive as events after a page's load).
    pub fn pump(&mut self, duration: Duration) -> Result<(), String> {
        let deadline = Instant::now() + duration;
        while self.read_until(deadline)?.is_some() {}
        Ok(())
    }

    /// A new page with the runtime, log and page domains enabled.
    pub fn new_tab(&mut self) -> Result<Tab, String> {
        let created = self.call(None, "Target.createTarget", json!({ "url": "about:blank" }))?;
        let target = created["targetId"].as_str().ok_or("no targetId")?.to_string();
        let attached = self.call(None, "Target.attachToTarget", json!({ "targetId": target, "flatten": true }))?;
        let session = attached["sessionId"].as_str().ok_or("no sessionId")?.to_string();
        let tab = Tab { target, session };
        for domain in ["Page", "Runtime", "Log"] {
            self.call(Some(&tab), &format!("{domain}.enable"), json!({}))?;
        }
        Ok(tab)
    }

    /// Opens `file` in `tab` and waits for its load event.
    pub fn navigate(&mut self, tab: &Tab, file: &Path) -> Result<(), String> {
        let url = format!("file://{}", file.canonicalize().map_err(|e| format!("{}: {e}", file.display()))?.display());
        let seen = self.events.len();
        let reply = self.call(Some(tab), "Page.navigate", json!({ "url": url }))?;
        if let Some(error) = reply.get("errorText") {
            return Err(format!("{url}: {error}"));
        }
        let deadline = Instant::now() + TIMEOUT;
        loop {
            let loaded = self.events[seen..]
                .iter()
                .any(|e| e["method"] == "Page.loadEventFired" && e["sessionId"].as_str() == Some(&tab.session));
            if loaded {
                return Ok(());
            }
            if Instant::now() >= deadline {
                return Err(format!("{url} did not load within {TIMEOUT:?}"));
            }
            self.pump(Duration::from_millis(50))?;
        }
    }

    /// The value of a JavaScript expression in the page; an exception is an error.
    pub fn evaluate(&mut self, tab: &Tab, expression: &str) -> Result<Value, String> {
        let reply =
            self.call(Some(tab), "Runtime.evaluate", json!({ "expression": expression, "returnByValue": true }))?;
        if let Some(details) = reply.get("exceptionDetails") {
            return Err(format!("{expression}: {details}"));
        }
        Ok(reply["result"]["value"].clone())
    }

    /// A PNG of the page as drawn.
    pub fn screenshot(&mut self, tab: &Tab) -> Result<Vec<u8>, String> {
        let reply = self.call(Some(tab), "Page.captureScreenshot", json!({ "format": "png", "fromSurface": true }))?;
        let data = reply["data"].as_str().ok_or("no screenshot data")?;
        base64::engine::general_purpose::STANDARD.decode(data).map_err(|e| format!("screenshot: {e}"))
    }

    /// What `tab`'s page said: console errors, exceptions, log entries of level error.
    pub fn complaints(&self, tab: &Tab) -> Vec<String> {
        self.events.iter().filter(|e| e["sessionId"].as_str() == Some(&tab.session)).filter_map(complaint).collect()
    }

    pub fn close_tab(&mut self, tab: Tab) -> Result<(), String> {
        self.call(None, "Target.closeTarget", json!({ "targetId": tab.target })).map(|_| ())
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn complaint(event: &Value) -> Option<String> {
    let params = &event["params"];
    match event["method"].as_str()? {
        "Runtime.consoleAPICalled" if params["type"] == "error" => {
            let args: Vec<String> = params["args"].as_array()?.iter().map(|a| a["value"].to_string()).collect();
            Some(format!("console.error: {args:?}"))
        }
        "Runtime.exceptionThrown" => Some(format!("exception: {}", params["exceptionDetails"])),
        "Log.entryAdded" if params["entry"]["level"] == "error" => {
            Some(format!("log error: {} ({})", params["entry"]["text"], params["entry"]["url"]))
        }
        _ => None,
    }
}

/// The port and path Chromium writes to `announced` once its DevTools server listens.
fn wait_for_endpoint(child: &mut Child, announced: &Path) -> Result<(u16, String), String> {
    let deadline = Instant::now() + TIMEOUT;
    while Instant::now() < deadline {
        if let Ok(Some(status)) = child.try_wait() {
            return Err(format!("Chromium exited before listening: {status}"));
        }
        if let Ok(text) = std::fs::read_to_string(announced) {
            let mut lines = text.lines();
            if let (Some(port), Some(path)) = (lines.next(), lines.next())
                && let Ok(port) = port.trim().parse()
            {
                return Ok((port, path.trim().to_string()));
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    Err(format!("Chromium did not announce its DevTools port in {} within {TIMEOUT:?}", announced.display()))
}
