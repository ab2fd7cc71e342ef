//! Opening the Zenoh session of either side: the body listens (on loopback unless told
//! otherwise, and then only with authentication), the brain connects to it. Multicast
//! scouting is off: a body is reached at the endpoint it was given, never found.

use std::path::{Path, PathBuf};

use zenoh::Wait;

/// A TCP endpoint in Zenoh's form, `tcp/HOST:PORT`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Endpoint {
    text: String,
    host: String,
    port: u16,
}

/// What went wrong on the network.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    /// An endpoint that is not `tcp/HOST:PORT`.
    #[error("endpoint '{0}': expected tcp/HOST:PORT, such as tcp/127.0.0.1:7447")]
    Endpoint(String),
    /// Listening beyond loopback without credentials.
    #[error(
        "--listen {0}: a body listening beyond loopback must authenticate its brain; give --auth FILE (lines user:password)"
    )]
    Unauthenticated(String),
    /// The credentials file could not be used.
    #[error("--auth {path}: {message}")]
    Auth { path: PathBuf, message: String },
    /// Zenoh could not open the session (the port taken, the peer refused or absent).
    #[error("{what}: {message}")]
    Open { what: String, message: String },
    /// The peer stopped answering.
    #[error("the {peer} said nothing for {silent_ms} ms (its bound): it is gone")]
    Silent { peer: &'static str, silent_ms: u64 },
    /// The peer is alive (its heartbeat goes on) but answered nothing.
    #[error("the {peer} is alive but answered nothing for {waited_ms} ms: it is stuck")]
    Stuck { peer: &'static str, waited_ms: u64 },
    /// The peer answered, but not as the protocol says.
    #[error("{0}")]
    Protocol(String),
}

impl Endpoint {
    /// Parses `tcp/HOST:PORT` (HOST a name, an IPv4 address or a bracketed IPv6 address).
    pub fn parse(s: &str) -> Result<Self, NetError> {
        let bad = || NetError::Endpoint(s.to_owned());
        let rest = s.strip_prefix("tcp/").ok_or_else(bad)?;
        let (host, port) = rest.rsplit_once(':').ok_or_else(bad)?;
        let port: u16 = port.parse().map_err(|_| bad())?;
        if host.is_empty() || port == 0 || host.contains('/') {
            return Err(bad());
        }
        Ok(Self {
            text: s.to_owned(),
            host: host
                .trim_start_matches('[')
                .trim_end_matches(']')
                .to_owned(),
            port,
        })
    }

    /// Whether the endpoint is on this machine's loopback.
    pub fn is_loopback(&self) -> bool {
        match self.host.parse::<std::net::IpAddr>() {
            Ok(ip) => ip.is_loopback(),
            Err(_) => self.host == "localhost",
        }
    }

    /// Whether something accepts a TCP connection at the endpoint within `within`.
    fn accepts_tcp(&self, within: std::time::Duration) -> bool {
        use std::net::ToSocketAddrs;
        (self.host.as_str(), self.port)
            .to_socket_addrs()
            .into_iter()
            .flatten()
            .any(|a| std::net::TcpStream::connect_timeout(&a, within).is_ok())
    }

    /// The endpoint as written.
    pub fn as_str(&self) -> &str {
        &self.text
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

/// Credentials: a file of `user:password` lines. The body accepts any of its lines; the brain
/// presents its file's first. Spaces around a line, a user or a password are not theirs
/// (Zenoh reads the body's file so), so `alice : secret` is alice's `secret` on both sides.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LinkAuth {
    path: PathBuf,
    user: String,
    password: String,
}

impl LinkAuth {
    /// Reads and checks the file at `path`.
    pub fn load(path: &Path) -> Result<Self, NetError> {
        let err = |message: String| NetError::Auth {
            path: path.to_owned(),
            message,
        };
        let text = crate::persist::read_text(path).map_err(|e| err(e.to_string()))?;
        let mut first = None;
        // Read as Zenoh reads the body's dictionary (each line trimmed, split at its first ':',
        // the user and the password trimmed), so that one file serves both sides.
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() {
                continue;
            }
            match line.split_once(':').map(|(u, p)| (u.trim(), p.trim())) {
                Some((u, p)) if !u.is_empty() && !p.is_empty() => {
                    first.get_or_insert((u.to_owned(), p.to_owned()));
                }
                _ => {
                    return Err(err(format!(
                        "line {}: expected user:password, both non-empty",
                        i + 1
                    )));
                }
            }
        }
        let (user, password) = first.ok_or_else(|| err("no user:password line".into()))?;
        let path = std::fs::canonicalize(path).map_err(|e| err(e.to_string()))?;
        Ok(Self {
            path,
            user,
            password,
        })
    }
}

fn base_config() -> zenoh::Config {
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"peer\""),
        ("scouting/multicast/enabled", "false"),
        ("listen/endpoints", "[]"),
        // No Zenoh admin space: the robot's keys are the only ones served.
        ("adminspace/enabled", "false"),
    ] {
        // The keys and values are this file's own: valid.
        c.insert_json5(k, v).expect("a valid zenoh setting");
    }
    c
}

fn json_string(s: &str) -> String {
    serde_json::to_string(s).expect("strings serialise")
}

/// Sets Zenoh's `key` to `value` (JSON5) in `c`; an error names the flag and endpoint it came
/// from.
fn setting(
    c: &mut zenoh::Config,
    key: &str,
    value: String,
    flag: &str,
    endpoint: &Endpoint,
) -> Result<(), NetError> {
    c.insert_json5(key, &value).map_err(|e| NetError::Open {
        what: format!("{flag} {endpoint}"),
        message: e.to_string(),
    })
}

/// The body's session, listening at `listen`; beyond loopback only with `auth`.
pub fn open_body(listen: &Endpoint, auth: Option<&LinkAuth>) -> Result<zenoh::Session, NetError> {
    if !listen.is_loopback() && auth.is_none() {
        return Err(NetError::Unauthenticated(listen.to_string()));
    }
    let mut c = base_config();
    let set = |c: &mut zenoh::Config, k: &str, v: String| setting(c, k, v, "--listen", listen);
    set(
        &mut c,
        "listen/endpoints",
        format!("[{}]", json_string(listen.as_str())),
    )?;
    set(&mut c, "listen/exit_on_failure", "true".into())?;
    if let Some(a) = auth {
        set(
            &mut c,
            "transport/auth/usrpwd/dictionary_file",
            json_string(&a.path.to_string_lossy()),
        )?;
    }
    zenoh::open(c).wait().map_err(|e| NetError::Open {
        what: format!("cannot listen at {listen}"),
        message: e.to_string(),
    })
}

/// How long the Zenoh handshake with a body that listens may take (ms): far more than it does.
pub const HANDSHAKE_MS: u64 = 3000;

/// The brain's session, connected to the body at `body` (waiting up to `timeout_ms` for it to
/// listen). A body that listens and does not complete the handshake within [`HANDSHAKE_MS`]
/// refused it: the credentials differ, and the error says so then, not at the timeout.
pub fn open_brain(
    body: &Endpoint,
    auth: Option<&LinkAuth>,
    timeout_ms: u64,
) -> Result<zenoh::Session, NetError> {
    use std::time::{Duration, Instant};
    let deadline = Instant::now() + Duration::from_millis(timeout_ms);
    // Wait for the body to listen (it may be starting), then shake hands.
    while !body.accepts_tcp(Duration::from_millis(500)) {
        if Instant::now() >= deadline {
            return Err(NetError::Open {
                what: format!("cannot reach the body at {body}"),
                message: format!(
                    "nothing accepted a connection there within {timeout_ms} ms: is `robotd \
                     body` running there, listening at that endpoint?"
                ),
            });
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    let left = deadline
        .saturating_duration_since(Instant::now())
        .as_millis() as u64;
    let handshake_ms = left.clamp(500, HANDSHAKE_MS);
    connect(body, auth, handshake_ms).map_err(|e| match e {
        NetError::Open { message, .. } => NetError::Open {
            what: format!(
                "the body at {body} listens but did not accept this brain's handshake within \
                 {handshake_ms} ms: the credentials differ ({}; both sides need the same \
                 --auth file, or neither)",
                if auth.is_some() {
                    "this brain presents --auth credentials the body does not accept, or the \
                     body was started without --auth"
                } else {
                    "this brain has no --auth, and the body asks for credentials"
                }
            ),
            // Zenoh's own words, without the source file it adds.
            message: message
                .split(" at /")
                .next()
                .unwrap_or(&message)
                .trim_end_matches('.')
                .to_owned(),
        },
        e => e,
    })
}

/// Opens the brain's Zenoh session to `body`, waiting up to `timeout_ms`.
fn connect(
    body: &Endpoint,
    auth: Option<&LinkAuth>,
    timeout_ms: u64,
) -> Result<zenoh::Session, NetError> {
    let mut c = base_config();
    let set = |c: &mut zenoh::Config, k: &str, v: String| setting(c, k, v, "--body", body);
    set(
        &mut c,
        "connect/endpoints",
        format!("[{}]", json_string(body.as_str())),
    )?;
    set(&mut c, "connect/exit_on_failure", "true".into())?;
    set(&mut c, "connect/timeout_ms", timeout_ms.to_string())?;
    if let Some(a) = auth {
        set(&mut c, "transport/auth/usrpwd/user", json_string(&a.user))?;
        set(
            &mut c,
            "transport/auth/usrpwd/password",
            json_string(&a.password),
        )?;
    }
    zenoh::open(c).wait().map_err(|e| NetError::Open {
        what: format!(
            "cannot reach the body at {body} (is `robotd body` running there, and are the credentials right?)"
        ),
        message: e.to_string(),
    })
}

/// The target of the events in which Zenoh says why it refused a peer (at debug level).
pub const AUTH_TARGET: &str = "zenoh_transport::unicast::establishment::accept";

/// A tracing layer that says, in robotd's log, when the body refused a peer's credentials.
/// Zenoh says it only in a debug event of its handshake ([`AUTH_TARGET`]): give this layer
/// those events (and the log's own filter need not show them).
pub struct RefusalLog;

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for RefusalLog {
    fn on_event(&self, event: &tracing::Event<'_>, _: tracing_subscriber::layer::Context<'_, S>) {
        struct Message(String);
        impl tracing::field::Visit for Message {
            fn record_debug(&mut self, f: &tracing::field::Field, v: &dyn std::fmt::Debug) {
                if f.name() == "message" {
                    self.0 = format!("{v:?}");
                }
            }
        }
        let mut m = Message(String::new());
        event.record(&mut m);
        if m.0.contains("Invalid") || m.0.contains("invalid") {
            let why = m.0.split(" at /").next().unwrap_or(&m.0).trim().to_owned();
            tracing::warn!(target: "robotd::net", "refused a peer: its credentials are wrong ({why})");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_parse_and_know_loopback() {
        assert!(Endpoint::parse("tcp/127.0.0.1:7447").unwrap().is_loopback());
        assert!(Endpoint::parse("tcp/[::1]:7447").unwrap().is_loopback());
        assert!(Endpoint::parse("tcp/localhost:7447").unwrap().is_loopback());
        assert!(!Endpoint::parse("tcp/0.0.0.0:7447").unwrap().is_loopback());
        assert!(!Endpoint::parse("tcp/10.0.0.2:7447").unwrap().is_loopback());
        for bad in [
            "127.0.0.1:7447",
            "udp/1.2.3.4:1",
            "tcp/host",
            "tcp/:80",
            "tcp/h:0",
            "tcp/h:99999",
        ] {
            assert!(Endpoint::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn listening_beyond_loopback_needs_credentials() {
        let e = Endpoint::parse("tcp/0.0.0.0:7447").unwrap();
        assert!(matches!(
            open_body(&e, None),
            Err(NetError::Unauthenticated(_))
        ));
    }
}
