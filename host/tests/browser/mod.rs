//! A headless Chromium driven through its DevTools protocol over a pipe
//! (`--remote-debugging-pipe`: commands in on the child's fd 3, replies and
//! events out on its fd 4, each message JSON ended by a NUL byte), with no
//! crate beyond libc and serde_json. The protocol's methods are those of
//! the Chrome DevTools Protocol (chromedevtools.github.io/devtools-protocol).

use serde_json::{json, Value};
use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::os::fd::{FromRawFd, OwnedFd};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The Chromium binary: `$CHROMIUM`, else /usr/bin/chromium, else
/// `chromium` on the PATH.
pub fn find() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("CHROMIUM").map(PathBuf::from).filter(|p| p.is_file()) {
        return Some(p);
    }
    let usual = Path::new("/usr/bin/chromium");
    if usual.is_file() {
        return Some(usual.to_owned());
    }
    std::env::var_os("PATH")?
        .to_str()?
        .split(':')
        .map(|d| Path::new(d).join("chromium"))
        .find(|p| p.is_file())
}

/// Chromium for this test, or `None` (with the reason printed) where it
/// is not installed and `CI` is not set; under CI a missing Chromium fails.
pub fn chromium_or_skip(test: &str) -> Option<PathBuf> {
    let found = find();
    if found.is_none() {
        let how = "install it: apt-get install -y chromium (or set CHROMIUM to its binary)";
        assert!(std::env::var_os("CI").is_none(), "{test}: Chromium is needed and not installed; {how}");
        eprintln!("{test}: skipped, Chromium is not installed; {how}");
    }
    found
}

fn pipe() -> (OwnedFd, OwnedFd) {
    let mut fds = [0; 2];
    // SAFETY: pipe2 writes two descriptors into the array it is given.
    let rc = unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) };
    assert_eq!(rc, 0, "pipe2: {}", std::io::Error::last_os_error());
    // SAFETY: both descriptors were just opened and are owned here only.
    unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) }
}

/// A running headless Chromium.
pub struct Browser {
    child: Child,
    to: File,
    from: BufReader<File>,
    next: u64,
    /// Every event received so far (messages without an id).
    pub events: Vec<Value>,
    done: Arc<AtomicBool>,
    _profile: tempfile::TempDir,
}

impl Browser {
    /// Starts `exe` headless; it is killed after `limit` whatever happens,
    /// so that a hung browser fails the test instead of hanging it.
    pub fn launch(exe: &Path, limit: Duration) -> Self {
        let profile = tempfile::tempdir().unwrap();
        let (cmd_read, cmd_write) = pipe();
        let (reply_read, reply_write) = pipe();
        let (a, b) =
            (std::os::fd::AsRawFd::as_raw_fd(&cmd_read), std::os::fd::AsRawFd::as_raw_fd(&reply_write));
        let mut command = Command::new(exe);
        command
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--remote-debugging-pipe",
                "--no-first-run",
                "--no-default-browser-check",
                "--disable-extensions",
                "--disable-background-networking",
                "--hide-scrollbars",
                "--mute-audio",
                "--window-size=1280,900",
            ])
            .arg(format!("--user-data-dir={}", profile.path().display()))
            .arg("about:blank")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        // SAFETY: only async-signal-safe calls (fcntl, dup2, close) between fork and exec.
        unsafe {
            command.pre_exec(move || {
                // Moved above 10 first, so that dup2 onto 3 and 4 neither
                // clobbers the other nor keeps close-on-exec.
                let (a, b) = (libc::fcntl(a, libc::F_DUPFD, 10), libc::fcntl(b, libc::F_DUPFD, 10));
                if a < 0 || b < 0 || libc::dup2(a, 3) < 0 || libc::dup2(b, 4) < 0 {
                    return Err(std::io::Error::last_os_error());
                }
                libc::close(a);
                libc::close(b);
                Ok(())
            });
        }
        let child = command.spawn().unwrap_or_else(|e| panic!("cannot start {}: {e}", exe.display()));
        drop((cmd_read, reply_write));
        let done = Arc::new(AtomicBool::new(false));
        let (watch, pid) = (done.clone(), child.id() as libc::pid_t);
        std::thread::spawn(move || {
            let end = Instant::now() + limit;
            while Instant::now() < end {
                if watch.load(Ordering::SeqCst) {
                    return;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            if !watch.load(Ordering::SeqCst) {
                eprintln!("chromium still running after {limit:?}: killed");
                // SAFETY: signalling the child this test started.
                unsafe { libc::kill(pid, libc::SIGKILL) };
            }
        });
        Self {
            child,
            to: File::from(cmd_write),
            from: BufReader::new(File::from(reply_read)),
            next: 1,
            events: Vec::new(),
            done,
            _profile: profile,
        }
    }

    /// Sends `method` (to the page of `session`, if given) and waits for
    /// its reply: the result, or the protocol's error as text.
    pub fn call(&mut self, session: Option<&str>, method: &str, params: Value) -> Result<Value, String> {
        let id = self.next;
        self.next += 1;
        let mut message = json!({ "id": id, "method": method, "params": params });
        if let Some(s) = session {
            message["sessionId"] = json!(s);
        }
        let mut bytes = serde_json::to_vec(&message).unwrap();
        bytes.push(0);
        self.to.write_all(&bytes).map_err(|e| format!("{method}: cannot write to chromium: {e}"))?;
        loop {
            let mut buf = Vec::new();
            let n = self.from.read_until(0, &mut buf).map_err(|e| format!("{method}: {e}"))?;
            if n == 0 {
                return Err(format!("{method}: chromium closed the pipe"));
            }
            buf.pop();
            let reply: Value =
                serde_json::from_slice(&buf).map_err(|e| format!("{method}: bad message: {e}"))?;
            match reply.get("id").and_then(Value::as_u64) {
                Some(i) if i == id => {
                    return match reply.get("error") {
                        Some(e) => Err(format!("{method}: {e}")),
                        None => Ok(reply.get("result").cloned().unwrap_or(Value::Null)),
                    }
                }
                Some(_) => {}
                None => self.events.push(reply),
            }
        }
    }

    /// Opens `url` in a new page (errors and console reported from the
    /// start) and waits until `ready` evaluates true; its session.
    pub fn open(&mut self, url: &str, ready: &str, width: u32, height: u32) -> Result<String, String> {
        let target = self.call(None, "Target.createTarget", json!({ "url": "about:blank" }))?;
        let id = target["targetId"].as_str().ok_or("no targetId")?.to_owned();
        let attached =
            self.call(None, "Target.attachToTarget", json!({ "targetId": id, "flatten": true }))?;
        let session = attached["sessionId"].as_str().ok_or("no sessionId")?.to_owned();
        for method in ["Runtime.enable", "Log.enable", "Page.enable"] {
            self.call(Some(&session), method, json!({}))?;
        }
        self.call(
            Some(&session),
            "Emulation.setDeviceMetricsOverride",
            json!({ "width": width, "height": height, "deviceScaleFactor": 1, "mobile": false }),
        )?;
        self.call(Some(&session), "Page.navigate", json!({ "url": url }))?;
        let end = Instant::now() + Duration::from_secs(20);
        loop {
            if self.evaluate(&session, ready).ok().and_then(|v| v.as_bool()) == Some(true) {
                return Ok(session);
            }
            if Instant::now() > end {
                return Err(format!("{url}: `{ready}` not true after 20 s; errors: {:?}", self.errors()));
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Evaluates `expression` in the page, awaiting a promise; its value.
    pub fn evaluate(&mut self, session: &str, expression: &str) -> Result<Value, String> {
        let r = self.call(
            Some(session),
            "Runtime.evaluate",
            json!({ "expression": expression, "returnByValue": true, "awaitPromise": true }),
        )?;
        if let Some(e) = r.get("exceptionDetails") {
            return Err(format!("`{expression}` threw: {e}"));
        }
        Ok(r["result"].get("value").cloned().unwrap_or(Value::Null))
    }

    /// A PNG of the page's viewport.
    pub fn screenshot(&mut self, session: &str) -> Result<Vec<u8>, String> {
        let r = self.call(Some(session), "Page.captureScreenshot", json!({ "format": "png" }))?;
        base64(r["data"].as_str().ok_or("no screenshot data")?)
    }

    /// A mouse event at (x, y) CSS pixels: `mousePressed`, `mouseMoved` or `mouseReleased`.
    pub fn mouse(&mut self, session: &str, kind: &str, x: f64, y: f64) -> Result<(), String> {
        let buttons = if kind == "mouseReleased" { 0 } else { 1 };
        self.call(
            Some(session),
            "Input.dispatchMouseEvent",
            json!({ "type": kind, "x": x, "y": y, "button": "left", "buttons": buttons, "clickCount": 1 }),
        )
        .map(|_| ())
    }

    /// The console errors, uncaught exceptions and error log entries so far.
    pub fn errors(&self) -> Vec<String> {
        self.events
            .iter()
            .filter_map(|e| {
                let p = &e["params"];
                match e["method"].as_str()? {
                    "Runtime.exceptionThrown" => Some(format!("exception: {}", p["exceptionDetails"])),
                    "Runtime.consoleAPICalled" if p["type"] == "error" || p["type"] == "assert" => {
                        Some(format!("console.{}: {}", p["type"], p["args"]))
                    }
                    "Log.entryAdded" if p["entry"]["level"] == "error" => {
                        Some(format!("log: {}", p["entry"]))
                    }
                    _ => None,
                }
            })
            .collect()
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        self.done.store(true, Ordering::SeqCst);
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Decodes standard base64 (what the protocol sends binary data as).
pub fn base64(text: &str) -> Result<Vec<u8>, String> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => Some(c - b'A'),
        b'a'..=b'z' => Some(c - b'a' + 26),
        b'0'..=b'9' => Some(c - b'0' + 52),
        b'+' => Some(62),
        b'/' => Some(63),
        _ => None,
    };
    let mut out = Vec::with_capacity(text.len() * 3 / 4);
    let (mut acc, mut bits) = (0u32, 0);
    for c in text.bytes().filter(|c| !c.is_ascii_whitespace() && *c != b'=') {
        acc = acc << 6 | u32::from(value(c).ok_or_else(|| format!("`{}` is not base64", c as char))?);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
        }
    }
    Ok(out)
}
