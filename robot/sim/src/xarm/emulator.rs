//! The xArm controller emulator: the command port and a report port on TCP, fronting a
//! [`Controller`] whose physics runs in its own thread at `time_scale` × wall-clock time.
//!
//! Behaviour on the wire (what `xarm-protocol.md` asks of a controller, and how the emulator
//! treats bad input):
//! - every request is answered, echoing transaction id, protocol id and register; the SDK's
//!   heartbeat (protocol id 1) is read and ignored;
//! - a request whose parameters do not fit a known register is answered with the "invalid"
//!   status bit (0x08) and no data; an unknown register likewise (and logged);
//! - a frame whose length field is 0 or above 1024, or whose protocol id is above 3, cannot be
//!   re-synchronised: that client's connection is closed; partial frames wait for the rest;
//! - a client that disconnects mid-move leaves the move running (as a real controller does);
//!   the next client sees it finish;
//! - at most `max_clients` command clients and as many report clients at once; further
//!   connections are closed at once; each client has its own thread, so a stalled or
//!   misbehaving client never delays another (report clients whose socket stays full for 1 s
//!   are dropped).
//!
//! Binds to loopback unless told otherwise.

use std::io::{Read, Write};
use std::net::{IpAddr, Ipv4Addr, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::controller::Controller;
use stovsg_robot::xarm::command::Command;
use stovsg_robot::xarm::report::ReportKind;
use stovsg_robot::xarm::wire::{
    FrameReader, PROTOCOL_HEARTBEAT, RawFrame, Response, STATUS_INVALID,
};

/// Emulator settings.
#[derive(Clone, Debug)]
pub struct EmulatorConfig {
    /// Address to bind (default 127.0.0.1).
    pub bind: IpAddr,
    /// Command port (the real controller's is 502; 0 picks a free one).
    pub port: u16,
    /// Report port (30002 for the rich stream; 0 picks a free one).
    pub report_port: u16,
    /// Which report stream the report port serves.
    pub report_kind: ReportKind,
    /// Report frames per second.
    pub report_hz: f64,
    /// Simultaneous clients per port.
    pub max_clients: usize,
    /// Simulated seconds per wall-clock second.
    pub time_scale: f64,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        Self {
            bind: IpAddr::V4(Ipv4Addr::LOCALHOST),
            port: 502,
            report_port: 30002,
            report_kind: ReportKind::Rich,
            report_hz: 10.0,
            max_clients: 4,
            time_scale: 1.0,
        }
    }
}

struct Shared {
    controller: Mutex<Controller>,
    stop: AtomicBool,
    clients: AtomicUsize,
    report_clients: AtomicUsize,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Controller> {
        self.controller.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// A running emulator.
pub struct Emulator {
    shared: Arc<Shared>,
    threads: Vec<JoinHandle<()>>,
    /// The command port's address.
    pub command_addr: SocketAddr,
    /// The report port's address.
    pub report_addr: SocketAddr,
}

impl Emulator {
    /// Binds both ports and starts the physics, accept and report threads.
    pub fn start(controller: Controller, cfg: &EmulatorConfig) -> std::io::Result<Emulator> {
        let cmd = TcpListener::bind((cfg.bind, cfg.port))?;
        let rep = TcpListener::bind((cfg.bind, cfg.report_port))?;
        cmd.set_nonblocking(true)?;
        rep.set_nonblocking(true)?;
        let shared = Arc::new(Shared {
            controller: Mutex::new(controller),
            stop: AtomicBool::new(false),
            clients: AtomicUsize::new(0),
            report_clients: AtomicUsize::new(0),
        });
        let (command_addr, report_addr) = (cmd.local_addr()?, rep.local_addr()?);
        let mut threads = Vec::new();
        let s = shared.clone();
        let scale = cfg.time_scale.max(1e-3);
        threads.push(std::thread::spawn(move || physics(s, scale)));
        let s = shared.clone();
        let max = cfg.max_clients.max(1);
        threads.push(std::thread::spawn(move || {
            accept(s, cmd, max, command_client, |s| &s.clients)
        }));
        let s = shared.clone();
        let (kind, hz) = (cfg.report_kind, cfg.report_hz.clamp(0.5, 250.0));
        threads.push(std::thread::spawn(move || {
            accept(
                s,
                rep,
                max,
                move |s, stream| report_client(s, stream, kind, hz),
                |s| &s.report_clients,
            )
        }));
        Ok(Emulator {
            shared,
            threads,
            command_addr,
            report_addr,
        })
    }

    /// Runs `f` on the controller (between physics steps).
    pub fn with_controller<R>(&self, f: impl FnOnce(&mut Controller) -> R) -> R {
        f(&mut self.shared.lock())
    }

    /// Stops every thread and gives the controller back.
    pub fn shutdown(mut self) -> Controller {
        self.shared.stop.store(true, Ordering::SeqCst);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
        // Client threads hold clones until they notice the stop flag (within 100 ms).
        let mut shared = self.shared.clone();
        drop(self);
        loop {
            match Arc::try_unwrap(shared) {
                Ok(s) => return s.controller.into_inner().unwrap_or_else(|p| p.into_inner()),
                Err(back) => {
                    shared = back;
                    std::thread::sleep(Duration::from_millis(10));
                }
            }
        }
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// Keeps simulated time at `scale` × the wall-clock time since start.
fn physics(s: Arc<Shared>, scale: f64) {
    let wall0 = Instant::now();
    let sim0 = s.lock().sim_time();
    while !s.stop.load(Ordering::SeqCst) {
        {
            let mut c = s.lock();
            let due = sim0 + wall0.elapsed().as_secs_f64() * scale;
            let dt = c.backend.world.timestep();
            // At most 0.1 s of simulation per pass, so a slow machine lags instead of stalling.
            let mut n = 0;
            while c.sim_time() + 0.5 * dt < due && n < (0.1 / dt) as usize {
                c.tick();
                n += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn accept(
    s: Arc<Shared>,
    listener: TcpListener,
    max: usize,
    serve: impl Fn(Arc<Shared>, TcpStream) + Send + Clone + 'static,
    count: fn(&Shared) -> &AtomicUsize,
) {
    while !s.stop.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((stream, peer)) => {
                if count(&s).load(Ordering::SeqCst) >= max {
                    tracing::warn!("emulator: refusing {peer}: {max} clients already");
                    drop(stream);
                    continue;
                }
                count(&s).fetch_add(1, Ordering::SeqCst);
                let (s2, serve) = (s.clone(), serve.clone());
                std::thread::spawn(move || {
                    let _ = stream.set_nonblocking(false);
                    serve(s2.clone(), stream);
                    count(&s2).fetch_sub(1, Ordering::SeqCst);
                });
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(10));
            }
            Err(e) => {
                tracing::warn!("emulator: accept failed: {e}");
                std::thread::sleep(Duration::from_millis(50));
            }
        }
    }
}

/// The answer to one request frame (`None` for the heartbeat).
pub fn answer(c: &mut Controller, f: &RawFrame) -> Option<Response> {
    if f.protocol == PROTOCOL_HEARTBEAT {
        return None;
    }
    let register = f.register();
    let (status, data) = match Command::decode(register, f.body.get(1..).unwrap_or(&[])) {
        Ok(cmd) => c.handle(&cmd),
        Err(e) => {
            tracing::debug!("emulator: {e}");
            (c.status() | STATUS_INVALID, vec![])
        }
    };
    Some(Response {
        transaction: f.transaction,
        protocol: f.protocol,
        register,
        status,
        data,
    })
}

fn command_client(s: Arc<Shared>, mut stream: TcpStream) {
    let _ = stream.set_read_timeout(Some(Duration::from_millis(100)));
    let _ = stream.set_write_timeout(Some(Duration::from_secs(1)));
    let _ = stream.set_nodelay(true);
    let mut reader = FrameReader::new();
    let mut buf = [0u8; 4096];
    while !s.stop.load(Ordering::SeqCst) {
        match stream.read(&mut buf) {
            Ok(0) => return,
            Ok(n) => reader.push(&buf[..n]),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                continue;
            }
            Err(_) => return,
        }
        loop {
            match reader.next_frame() {
                Ok(Some(f)) => {
                    let reply = answer(&mut s.lock(), &f);
                    if let Some(r) = reply
                        && stream.write_all(&r.to_raw().encode()).is_err()
                    {
                        return;
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    tracing::warn!("emulator: closing a client: {e}");
                    return;
                }
            }
        }
    }
}

fn report_client(s: Arc<Shared>, mut stream: TcpStream, kind: ReportKind, hz: f64) {
    let _ = stream.set_write_timeout(Some(Duration::from_secs(1)));
    let _ = stream.set_nodelay(true);
    let period = Duration::from_secs_f64(1.0 / hz);
    let mut next = Instant::now();
    while !s.stop.load(Ordering::SeqCst) {
        let frame = s.lock().report(kind).encode();
        if stream.write_all(&frame).is_err() {
            return;
        }
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
}
