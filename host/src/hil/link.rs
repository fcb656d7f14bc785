//! One robot's link: a firmware image under QEMU, over its UART (the QEMU
//! process's stdin and stdout).
//!
//! Each exchange sends one sense frame and waits for the control frame with
//! the same sequence number. A reply that does not come within the
//! deadline, or a `BadFrame` answer (the robot received corrupted bytes), is
//! retried up to `retries` times; after that the exchange fails. A link
//! whose QEMU process has exited fails at once. Gain-update steps share the
//! link ([`QemuLink::update_step`]). A link spawned with a monitor socket
//! ([`QemuLink::spawn_with_monitor`]) can stop the machine and save its
//! memory, as a power cut leaves a robot's flash ([`QemuLink::power_cut`]).

use flocktune_firmware::deploy::board::Board;
use flocktune_firmware::deploy::boot::BootLine;
use flocktune_firmware::link::{self, FrameReader, LinkError, HOST_SCRATCH, MAX_HOST_WIRE, MAX_ROBOT_WIRE};
use flocktune_shared::frame::{ControlFrame, ControlStatus, HostFrame, RobotFrame, SenseFrame};
use flocktune_shared::update::{UpdateReply, UpdateRequest};
use std::fmt;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

/// qemu-system-arm's arguments for an mps2-an386 robot with semihosting,
/// before the UART's `-serial` choice and `-kernel IMAGE`.
pub const QEMU_MACHINE: [&str; 10] = qemu_machine(Board::Mps2An386);

/// qemu-system-arm's arguments for a robot of `board` with semihosting,
/// before the UART's `-serial` choice (the first serial port: UART0 of
/// mps2-an386, USART1 of the STM32F405) and `-kernel IMAGE`.
pub const fn qemu_machine(board: Board) -> [&'static str; 10] {
    [
        "-cpu",
        "cortex-m4",
        "-machine",
        board.qemu_machine(),
        "-display",
        "none",
        "-monitor",
        "none",
        "-semihosting-config",
        "enable=on,target=native",
    ]
}

/// Longest boot line read from an image, bytes.
const MAX_BOOT_LINE: u64 = 4096;

/// Why a link or an exchange failed.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum HilError {
    /// qemu-system-arm could not be started.
    Spawn(String),
    /// The QEMU process was started without pipes to its UART.
    NoPipes,
    /// The image printed no boot line in time.
    NoBoot,
    /// The image's first line is not a boot line.
    UnknownBootLine(String),
    /// The QEMU process has exited (or its UART closed).
    Died,
    /// No valid reply within the deadline, after every retry.
    Timeout {
        /// Attempts made.
        attempts: u32,
    },
    /// The frame could not be encoded.
    Encode(LinkError),
    /// The QEMU monitor could not be reached or did not do what was asked.
    Monitor(String),
    /// A frame given to send as a control step's is not a sense frame.
    NotASenseFrame,
}

impl fmt::Display for HilError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Spawn(e) => write!(f, "cannot start qemu-system-arm: {e}"),
            Self::NoPipes => f.write_str("the QEMU process has no pipes to its UART"),
            Self::NoBoot => f.write_str("the firmware image did not boot (no boot line on its UART)"),
            Self::UnknownBootLine(line) => {
                write!(f, "the firmware image's first line is not a flocktune boot line: {line:?}")
            }
            Self::Died => f.write_str("the QEMU process exited"),
            Self::Timeout { attempts } => write!(f, "no valid reply after {attempts} attempts"),
            Self::Encode(e) => write!(f, "cannot encode the frame: {e}"),
            Self::Monitor(e) => write!(f, "QEMU monitor: {e}"),
            Self::NotASenseFrame => f.write_str("the frame to send for a control step is not a sense frame"),
        }
    }
}

impl std::error::Error for HilError {}

/// A fault to inject into the first attempt of an exchange (for tests).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// Flip a byte of the frame on the wire.
    Corrupt,
    /// Do not send the frame at all.
    Drop,
}

/// One QEMU robot.
pub struct QemuLink {
    child: Child,
    stdin: ChildStdin,
    replies: Receiver<Result<RobotFrame, LinkError>>,
    /// The image's boot line.
    pub boot_line: String,
    scratch: Vec<u8>,
    wire: Vec<u8>,
    monitor: Option<std::path::PathBuf>,
    /// The id the next update step gets.
    next_update_id: u16,
}

/// A sense frame on its way to a robot, its answer not read yet.
#[derive(Clone, Copy, Debug)]
pub struct Pending {
    /// The frame's sequence number, which its answer carries.
    seq: u32,
    /// Its encoded length (the encoding stays in the link for a resend).
    len: usize,
    /// When it was sent.
    sent: Instant,
}

/// A completed exchange.
#[derive(Clone, Copy, Debug)]
pub struct Exchange {
    /// The robot's answer.
    pub reply: ControlFrame,
    /// Attempts it took (1 without retries).
    pub attempts: u32,
    /// Time from the last send to the reply.
    pub round_trip: Duration,
}

impl QemuLink {
    /// Boots `image` under QEMU (the machine of the board it is built for:
    /// mps2-an386, or netduinoplus2 for the STM32F405) and waits for its
    /// boot line.
    ///
    /// QEMU is killed when the link is dropped, and also when the thread
    /// that spawned it ends (Linux's parent-death signal), so that a
    /// `flocktune` killed mid-run leaves no QEMU behind: keep a link within
    /// the thread that made it.
    pub fn spawn(image: &Path, boot_timeout: Duration) -> Result<Self, HilError> {
        Self::spawn_inner(image, boot_timeout, None)
    }

    /// [`QemuLink::spawn`] with QEMU's machine protocol (QMP) on the unix
    /// socket `socket` (created; it must not exist), for [`QemuLink::power_cut`].
    pub fn spawn_with_monitor(image: &Path, boot_timeout: Duration, socket: &Path) -> Result<Self, HilError> {
        Self::spawn_inner(image, boot_timeout, Some(socket))
    }

    fn spawn_inner(image: &Path, boot_timeout: Duration, monitor: Option<&Path>) -> Result<Self, HilError> {
        let elf = crate::files::read_bounded(image, crate::limits::MAX_IMAGE_BYTES)
            .map_err(|e| HilError::Spawn(format!("cannot read the image: {e}")))?;
        let board = crate::image::Image::parse(elf).map_err(|e| HilError::Spawn(e.to_string()))?.board();
        let mut args: Vec<String> = qemu_machine(board).iter().map(|a| (*a).to_owned()).collect();
        if let Some(socket) = monitor {
            // A comma in an option's value is written twice.
            let path =
                socket.to_str().ok_or_else(|| HilError::Spawn("the socket's path is not UTF-8".into()))?;
            args.extend(["-qmp".to_owned(), format!("unix:{},server=on,wait=off", path.replace(',', ",,"))]);
        }
        let mut command = Command::new("qemu-system-arm");
        command.args(&args).args(["-serial", "stdio", "-kernel"]).arg(image);
        let parent = std::process::id();
        // SAFETY: between fork and exec the closure calls only prctl,
        // getppid and _exit, which are async-signal-safe.
        unsafe {
            std::os::unix::process::CommandExt::pre_exec(&mut command, move || {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
                // The parent died before the signal was set: go with it.
                if libc::getppid() as u32 != parent {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
        let mut child = command
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| HilError::Spawn(e.to_string()))?;
        let (Some(stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
            let _ = child.kill();
            let _ = child.wait();
            return Err(HilError::NoPipes);
        };
        let (boot_tx, boot_rx) = mpsc::channel();
        let (tx, replies) = mpsc::channel();
        std::thread::spawn(move || {
            let mut reader = BufReader::new(stdout);
            let mut line = String::new();
            // A boot line is short: an image that sends no newline cannot make it grow.
            if (&mut reader).take(MAX_BOOT_LINE).read_line(&mut line).unwrap_or(0) == 0 {
                return;
            }
            let _ = boot_tx.send(line.trim_end().to_owned());
            let mut frames: FrameReader<{ 2 * MAX_ROBOT_WIRE }> = FrameReader::new();
            for byte in reader.bytes() {
                let Ok(byte) = byte else { return };
                if let Some(frame) = frames.push(byte) {
                    let msg = frame.and_then(link::decode::<RobotFrame>);
                    if tx.send(msg).is_err() {
                        return;
                    }
                }
            }
        });
        let mut link = Self {
            child,
            stdin,
            replies,
            boot_line: String::new(),
            scratch: vec![0; HOST_SCRATCH],
            wire: vec![0; MAX_HOST_WIRE],
            monitor: monitor.map(Path::to_owned),
            next_update_id: 0,
        };
        match boot_rx.recv_timeout(boot_timeout) {
            Ok(line) => link.boot_line = line,
            Err(_) => {
                link.kill();
                return Err(HilError::NoBoot);
            }
        }
        Ok(link)
    }

    /// What the image's boot line says about its gains.
    pub fn boot(&self) -> Result<BootLine<'_>, HilError> {
        BootLine::parse(&self.boot_line).ok_or_else(|| HilError::UnknownBootLine(self.boot_line.clone()))
    }

    /// The QEMU process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Writes raw bytes to the robot's UART.
    pub fn send_raw(&mut self, bytes: &[u8]) -> Result<(), HilError> {
        self.stdin.write_all(bytes).and_then(|()| self.stdin.flush()).map_err(|_| HilError::Died)
    }

    /// Waits up to `deadline` for the next reply of any kind.
    pub fn next_reply(&mut self, deadline: Duration) -> Result<Result<RobotFrame, LinkError>, HilError> {
        match self.replies.recv_timeout(deadline) {
            Ok(r) => Ok(r),
            Err(RecvTimeoutError::Timeout) => Err(HilError::Timeout { attempts: 1 }),
            Err(RecvTimeoutError::Disconnected) => Err(HilError::Died),
        }
    }

    /// Sends `frame` and waits for its answer, retrying as described above.
    pub fn exchange(
        &mut self,
        frame: &SenseFrame,
        deadline: Duration,
        retries: u32,
        fault: Option<Fault>,
    ) -> Result<Exchange, HilError> {
        let pending = self.send_frame(&HostFrame::Sense(frame.clone()), fault)?;
        self.finish(pending, deadline, retries)
    }

    /// Sends sense frame `frame` once (with `fault` applied) without waiting for its
    /// answer, so that frames to several robots can be in flight at once;
    /// [`QemuLink::finish`] reads the answer.
    pub fn send_frame(&mut self, frame: &HostFrame, fault: Option<Fault>) -> Result<Pending, HilError> {
        let seq = match frame {
            HostFrame::Sense(f) => f.seq,
            HostFrame::SenseSending(f) => f.seq,
            HostFrame::Update { .. } => return Err(HilError::NotASenseFrame),
        };
        let len = link::encode(frame, &mut self.scratch, &mut self.wire).map_err(HilError::Encode)?;
        let mut bytes = self.wire[..len].to_vec();
        match fault {
            Some(Fault::Drop) => bytes.clear(),
            Some(Fault::Corrupt) => bytes[len / 2] ^= 0x5a,
            None => {}
        }
        if !bytes.is_empty() && bytes[len / 2] == 0 {
            // A corruption that made a delimiter; the robot sees two bad frames.
            bytes[len / 2] = 1;
        }
        let sent = Instant::now();
        self.send_raw(&bytes)?;
        Ok(Pending { seq, len, sent })
    }

    /// Waits for the answer to a frame [`QemuLink::send_frame`] sent, up
    /// to `deadline` after each send, sending the frame again (intact) up
    /// to `retries` times after a timeout or a `BadFrame` answer.
    pub fn finish(
        &mut self,
        pending: Pending,
        deadline: Duration,
        retries: u32,
    ) -> Result<Exchange, HilError> {
        let mut sent = pending.sent;
        for attempt in 1..=retries + 1 {
            if attempt > 1 {
                sent = Instant::now();
                let frame = self.wire[..pending.len].to_vec();
                self.send_raw(&frame)?;
            }
            let answer = self.await_answer(sent + deadline, |frame| match frame {
                RobotFrame::Control(reply)
                    if reply.seq == pending.seq && reply.status != ControlStatus::BadFrame =>
                {
                    Some(reply)
                }
                _ => None,
            })?;
            if let Some(reply) = answer {
                return Ok(Exchange { reply, attempts: attempt, round_trip: sent.elapsed() });
            }
        }
        Err(HilError::Timeout { attempts: retries + 1 })
    }

    /// Waits until `until` for the frame `pick` takes: `Some` with it,
    /// `None` after a timeout or a `BadFrame` answer (our bytes arrived
    /// damaged: the caller sends again). Other frames (stale, damaged) are
    /// passed over.
    fn await_answer<T>(
        &mut self,
        until: Instant,
        mut pick: impl FnMut(RobotFrame) -> Option<T>,
    ) -> Result<Option<T>, HilError> {
        loop {
            let left = until.saturating_duration_since(Instant::now());
            match self.replies.recv_timeout(left) {
                Ok(Ok(RobotFrame::Control(c))) if c.status == ControlStatus::BadFrame => break,
                Ok(Ok(frame)) => {
                    if let Some(answer) = pick(frame) {
                        return Ok(Some(answer));
                    }
                }
                Ok(Err(_)) => continue,
                Err(RecvTimeoutError::Timeout) => break,
                Err(RecvTimeoutError::Disconnected) => return Err(HilError::Died),
            }
        }
        if self.child.try_wait().ok().flatten().is_some() {
            return Err(HilError::Died);
        }
        Ok(None)
    }

    /// Sends one update step and waits up to `deadline` for its answer,
    /// sending it again (intact) up to `retries` times after a timeout or a
    /// `BadFrame` answer. Every step may be repeated: the robot answers a
    /// repeated chunk with its progress again.
    pub fn update_step(
        &mut self,
        request: &UpdateRequest,
        deadline: Duration,
        retries: u32,
    ) -> Result<UpdateReply, HilError> {
        let id = self.next_update_id;
        self.next_update_id = id.wrapping_add(1);
        let frame = HostFrame::Update { id, request: request.clone() };
        let len = link::encode(&frame, &mut self.scratch, &mut self.wire).map_err(HilError::Encode)?;
        let bytes = self.wire[..len].to_vec();
        for _ in 0..=retries {
            self.send_raw(&bytes)?;
            // Only this step's answer: a late one to an earlier step has another id.
            let answer = self.await_answer(Instant::now() + deadline, |frame| match frame {
                RobotFrame::Update { id: answered, reply } if answered == id => Some(reply),
                _ => None,
            })?;
            if let Some(reply) = answer {
                return Ok(reply);
            }
        }
        Err(HilError::Timeout { attempts: retries + 1 })
    }

    /// Stops the machine where it is, saves `len` bytes of its memory from
    /// `address` to `file` (what a power cut leaves in a robot's flash), and
    /// ends the QEMU process. Needs a link spawned with a monitor (QEMU's
    /// machine protocol, QMP: JSON answers with explicit errors).
    pub fn power_cut(mut self, address: u64, len: usize, file: &Path) -> Result<(), HilError> {
        use std::os::unix::net::UnixStream;
        let socket = self.monitor.clone().ok_or_else(|| HilError::Monitor("no monitor socket".into()))?;
        let failed = |e: std::io::Error| HilError::Monitor(e.to_string());
        let stream = UnixStream::connect(&socket).map_err(failed)?;
        stream.set_read_timeout(Some(Duration::from_secs(30))).map_err(failed)?;
        let mut reader = BufReader::new(stream.try_clone().map_err(failed)?);
        let mut writer = stream;
        // Each line QEMU sends is one JSON object: the greeting, events, answers.
        let mut answer = |command: Option<serde_json::Value>| -> Result<(), HilError> {
            if let Some(c) = &command {
                writeln!(writer, "{c}").map_err(failed)?;
            }
            loop {
                let mut line = String::new();
                if reader.read_line(&mut line).map_err(failed)? == 0 {
                    return Err(HilError::Monitor("QEMU closed its monitor".into()));
                }
                let v: serde_json::Value = serde_json::from_str(&line)
                    .map_err(|_| HilError::Monitor(format!("not QMP: {}", line.trim())))?;
                if command.is_none() && v.get("QMP").is_some() || v.get("return").is_some() {
                    return Ok(());
                }
                if let Some(e) = v.get("error") {
                    let what = command.as_ref().map_or_else(String::new, |c| c["execute"].to_string());
                    return Err(HilError::Monitor(format!("{what}: {}", e["desc"])));
                }
            }
        };
        let path = file.to_str().ok_or_else(|| HilError::Monitor("the file's path is not UTF-8".into()))?;
        answer(None)?;
        answer(Some(serde_json::json!({"execute": "qmp_capabilities"})))?;
        answer(Some(serde_json::json!({"execute": "stop"})))?;
        answer(Some(serde_json::json!({
            "execute": "pmemsave",
            "arguments": {"val": address, "size": len, "filename": path},
        })))?;
        self.kill();
        match std::fs::metadata(file) {
            Ok(m) if m.len() == len as u64 => Ok(()),
            _ => Err(HilError::Monitor(format!("pmemsave did not write {len} bytes to {path}"))),
        }
    }

    /// Ends the QEMU process.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for QemuLink {
    fn drop(&mut self) {
        self.kill();
    }
}
