//! The wire format: length-prefixed frames, each one [`Message`]. Parse and encode, nothing else.
//!
//! A frame is a little-endian `u32` body length followed by the body; the body is a one-byte tag
//! and the message's fields. Strings are a `u16` length and UTF-8 bytes, payloads a `u32`
//! length and raw bytes, integers little-endian. A body longer than the peer's maximum frame
//! size is refused before it is read. The first frame of a client is [`Message::Hello`], which
//! starts with the magic `UMRB` and carries [`PROTOCOL_VERSION`]; the router answers
//! [`Message::Welcome`] or [`Message::Refuse`] (then closes). The full protocol is in
//! `docs/bus.md`.

use bytes::{BufMut, Bytes, BytesMut};

/// Bumped on every incompatible change of the wire format.
pub const PROTOCOL_VERSION: u16 = 1;
/// The first four bytes of every hello: tells a UMR peer from anything else on the port.
pub const MAGIC: &[u8; 4] = b"UMRB";
/// Default limit on a frame's body, in bytes (both directions).
pub const DEFAULT_MAX_FRAME: usize = 8 * 1024 * 1024;
/// Length of the frame prefix.
pub const PREFIX_LEN: usize = 4;

/// What went wrong with a frame, naming the frame and the field.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    #[error("frame of {len} bytes exceeds the limit of {max} bytes")]
    TooLarge { len: usize, max: usize },
    #[error("empty frame (no message tag)")]
    Empty,
    #[error("unknown message tag {tag:#04x}")]
    UnknownTag { tag: u8 },
    #[error("{message} frame is truncated: field `{field}` needs {need} more bytes, {have} left")]
    Truncated {
        message: &'static str,
        field: &'static str,
        need: usize,
        have: usize,
    },
    #[error("{message} frame: field `{field}` is not valid UTF-8")]
    NotUtf8 {
        message: &'static str,
        field: &'static str,
    },
    #[error("{message} frame: field `{field}` has invalid value {value}")]
    BadValue {
        message: &'static str,
        field: &'static str,
        value: u64,
    },
    #[error("{message} frame has {extra} unexpected trailing bytes")]
    Trailing { message: &'static str, extra: usize },
    #[error("hello does not start with the UMR magic `UMRB`: the peer does not speak the UMR bus protocol")]
    BadMagic,
}

/// Publisher's choice for a full subscriber queue, as Zenoh's congestion control.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CongestionControl {
    /// Drop the oldest queued sample (and count it): sensor streams, where fresh beats complete.
    #[default]
    Drop,
    /// Wait for room: commands, where every message matters.
    Block,
}

/// Whether a sample is a value or the removal of one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleKind {
    Put,
    Delete,
}

/// What a declaration declares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeclKind {
    Subscriber,
    Queryable,
    Token,
    LivelinessSubscriber,
}

impl DeclKind {
    fn code(self) -> u8 {
        match self {
            DeclKind::Subscriber => 0,
            DeclKind::Queryable => 1,
            DeclKind::Token => 2,
            DeclKind::LivelinessSubscriber => 3,
        }
    }
    fn from_code(message: &'static str, c: u8) -> Result<Self, FrameError> {
        Ok(match c {
            0 => DeclKind::Subscriber,
            1 => DeclKind::Queryable,
            2 => DeclKind::Token,
            3 => DeclKind::LivelinessSubscriber,
            _ => {
                return Err(FrameError::BadValue {
                    message,
                    field: "kind",
                    value: c as u64,
                })
            }
        })
    }
}

/// A put or delete: sent by a publisher and forwarded unchanged (same bytes) to subscribers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Data {
    pub kind: SampleKind,
    pub congestion: CongestionControl,
    pub express: bool,
    /// Publisher's wall clock, nanoseconds since the Unix epoch.
    pub timestamp_ns: u64,
    pub key: String,
    pub payload: Bytes,
}

/// One message of the protocol. The comment on each says who sends it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Message {
    /// client → router, first frame.
    Hello { version: u16, name: String },
    /// router → client: accepted; `session_id` is unique for the router's lifetime.
    Welcome { version: u16, session_id: u64 },
    /// router → client: refused (then the router closes the connection).
    Refuse { reason: String },
    /// client → router. `history` asks a liveliness subscriber for the current tokens.
    Declare {
        kind: DeclKind,
        id: u32,
        key: String,
        history: bool,
    },
    /// client → router.
    Undeclare { kind: DeclKind, id: u32 },
    /// both ways.
    Data(Data),
    /// client → router: a query to the queryables (or, `liveliness`, to the token set).
    Get {
        qid: u32,
        liveliness: bool,
        timeout_ms: u32,
        key: String,
        parameters: String,
        payload: Option<Bytes>,
    },
    /// router → client: a query for one of the client's queryables.
    Query {
        rqid: u64,
        queryable: u32,
        key: String,
        parameters: String,
        payload: Option<Bytes>,
    },
    /// queryable → router (`qid` = the router's rqid) and router → querier (its own qid).
    Reply {
        qid: u64,
        ok: bool,
        key: String,
        payload: Bytes,
    },
    /// queryable → router: this queryable is done with the query. router → querier: every
    /// replier is done (or the timeout passed); no more replies will come.
    Final { qid: u64 },
    /// router → client: a token appeared (`alive`) or vanished. `sub` = 0 means every matching
    /// liveliness subscriber of the client; otherwise only that one (history on declaration).
    Liveliness { sub: u32, alive: bool, key: String },
}

mod tag {
    pub const HELLO: u8 = 0x01;
    pub const WELCOME: u8 = 0x02;
    pub const REFUSE: u8 = 0x03;
    pub const DECLARE: u8 = 0x10;
    pub const UNDECLARE: u8 = 0x11;
    pub const DATA: u8 = 0x20;
    pub const GET: u8 = 0x30;
    pub const QUERY: u8 = 0x31;
    pub const REPLY: u8 = 0x32;
    pub const FINAL: u8 = 0x33;
    pub const LIVELINESS: u8 = 0x40;

    /// The name of the message a tag starts, for logs and errors; `None` for an unknown tag.
    pub fn name(tag: u8) -> Option<&'static str> {
        Some(match tag {
            HELLO => "hello",
            WELCOME => "welcome",
            REFUSE => "refuse",
            DECLARE => "declare",
            UNDECLARE => "undeclare",
            DATA => "data",
            GET => "get",
            QUERY => "query",
            REPLY => "reply",
            FINAL => "final",
            LIVELINESS => "liveliness",
            _ => return None,
        })
    }
}

const FLAG_DELETE: u8 = 1;
const FLAG_BLOCK: u8 = 2;
const FLAG_EXPRESS: u8 = 4;

impl Message {
    /// The message's name, for logs and errors.
    pub fn name(&self) -> &'static str {
        tag::name(self.tag()).expect("every message's tag has a name")
    }

    /// The tag its body starts with.
    fn tag(&self) -> u8 {
        match self {
            Message::Hello { .. } => tag::HELLO,
            Message::Welcome { .. } => tag::WELCOME,
            Message::Refuse { .. } => tag::REFUSE,
            Message::Declare { .. } => tag::DECLARE,
            Message::Undeclare { .. } => tag::UNDECLARE,
            Message::Data(_) => tag::DATA,
            Message::Get { .. } => tag::GET,
            Message::Query { .. } => tag::QUERY,
            Message::Reply { .. } => tag::REPLY,
            Message::Final { .. } => tag::FINAL,
            Message::Liveliness { .. } => tag::LIVELINESS,
        }
    }

    /// Appends the whole frame (prefix and body) to `out`. Fails, leaving `out` as it was, if
    /// the body would exceed `max_frame` or a string field exceeds 65535 bytes.
    pub fn encode(&self, out: &mut BytesMut, max_frame: usize) -> Result<(), FrameError> {
        let start = out.len();
        out.put_u32_le(0);
        let result = self.encode_body(out);
        let len = out.len() - start - PREFIX_LEN;
        if let Err(e) = result {
            out.truncate(start);
            return Err(e);
        }
        if len > max_frame {
            out.truncate(start);
            return Err(FrameError::TooLarge {
                len,
                max: max_frame,
            });
        }
        out[start..start + PREFIX_LEN].copy_from_slice(&(len as u32).to_le_bytes());
        Ok(())
    }

    /// The whole frame as one buffer.
    pub fn to_frame(&self, max_frame: usize) -> Result<Bytes, FrameError> {
        let mut out = BytesMut::with_capacity(64 + self.payload_len());
        self.encode(&mut out, max_frame)?;
        Ok(out.freeze())
    }

    fn payload_len(&self) -> usize {
        match self {
            Message::Data(d) => d.key.len() + d.payload.len(),
            Message::Reply { key, payload, .. } => key.len() + payload.len(),
            Message::Get { key, payload, .. } | Message::Query { key, payload, .. } => {
                key.len() + payload.as_ref().map_or(0, |p| p.len())
            }
            _ => 0,
        }
    }

    /// The body: the tag, then the message's fields in order.
    fn encode_body(&self, out: &mut BytesMut) -> Result<(), FrameError> {
        let name = self.name();
        out.put_u8(self.tag());
        match self {
            Message::Hello { version, name: n } => {
                out.put_slice(MAGIC);
                out.put_u16_le(*version);
                put_str(out, name, "name", n)?;
            }
            Message::Welcome {
                version,
                session_id,
            } => {
                out.put_u16_le(*version);
                out.put_u64_le(*session_id);
            }
            Message::Refuse { reason } => put_str(out, name, "reason", reason)?,
            Message::Declare {
                kind,
                id,
                key,
                history,
            } => {
                out.put_u8(kind.code());
                out.put_u32_le(*id);
                out.put_u8(*history as u8);
                put_str(out, name, "key", key)?;
            }
            Message::Undeclare { kind, id } => {
                out.put_u8(kind.code());
                out.put_u32_le(*id);
            }
            Message::Data(d) => put_data_fields(out, &DataRef::of(d))?,
            Message::Get {
                qid,
                liveliness,
                timeout_ms,
                key,
                parameters,
                payload,
            } => {
                out.put_u32_le(*qid);
                out.put_u8(*liveliness as u8);
                out.put_u32_le(*timeout_ms);
                put_selector(out, name, key, parameters, payload)?;
            }
            Message::Query {
                rqid,
                queryable,
                key,
                parameters,
                payload,
            } => {
                out.put_u64_le(*rqid);
                out.put_u32_le(*queryable);
                put_selector(out, name, key, parameters, payload)?;
            }
            Message::Reply {
                qid,
                ok,
                key,
                payload,
            } => {
                out.put_u64_le(*qid);
                out.put_u8(*ok as u8);
                put_str(out, name, "key", key)?;
                out.put_slice(payload);
            }
            Message::Final { qid } => out.put_u64_le(*qid),
            Message::Liveliness { sub, alive, key } => {
                out.put_u32_le(*sub);
                out.put_u8(*alive as u8);
                put_str(out, name, "key", key)?;
            }
        }
        Ok(())
    }

    /// Parses a frame body (without the length prefix). Payloads share `body`'s memory.
    pub fn parse(body: &Bytes) -> Result<Message, FrameError> {
        let Some(&t) = body.first() else {
            return Err(FrameError::Empty);
        };
        let name = tag::name(t).ok_or(FrameError::UnknownTag { tag: t })?;
        let mut r = Reader {
            body,
            pos: 1,
            message: name,
        };
        let msg = read_fields(t, &mut r)?;
        r.finish()?;
        Ok(msg)
    }
}

/// The fields of the message tagged `t` (a known tag), in the order they were written.
fn read_fields(t: u8, r: &mut Reader<'_>) -> Result<Message, FrameError> {
    Ok(match t {
        tag::HELLO => read_hello(r)?,
        tag::WELCOME => Message::Welcome {
            version: r.u16("version")?,
            session_id: r.u64("session_id")?,
        },
        tag::REFUSE => Message::Refuse {
            reason: r.string("reason")?,
        },
        tag::DECLARE => Message::Declare {
            kind: DeclKind::from_code(r.message, r.u8("kind")?)?,
            id: r.u32("id")?,
            history: r.bool("history")?,
            key: r.string("key")?,
        },
        tag::UNDECLARE => Message::Undeclare {
            kind: DeclKind::from_code(r.message, r.u8("kind")?)?,
            id: r.u32("id")?,
        },
        tag::DATA => Message::Data(read_data(r)?),
        tag::GET => Message::Get {
            qid: r.u32("qid")?,
            liveliness: r.bool("liveliness")?,
            timeout_ms: r.u32("timeout_ms")?,
            key: r.string("key")?,
            parameters: r.string("parameters")?,
            payload: r.opt_payload()?,
        },
        tag::QUERY => Message::Query {
            rqid: r.u64("rqid")?,
            queryable: r.u32("queryable")?,
            key: r.string("key")?,
            parameters: r.string("parameters")?,
            payload: r.opt_payload()?,
        },
        tag::REPLY => Message::Reply {
            qid: r.u64("qid")?,
            ok: r.bool("ok")?,
            key: r.string("key")?,
            payload: r.rest(),
        },
        tag::FINAL => Message::Final { qid: r.u64("qid")? },
        tag::LIVELINESS => Message::Liveliness {
            sub: r.u32("sub")?,
            alive: r.bool("alive")?,
            key: r.string("key")?,
        },
        _ => unreachable!("parse checked the tag"),
    })
}

/// A hello: the magic first (anything else is not our protocol), then version and name.
fn read_hello(r: &mut Reader<'_>) -> Result<Message, FrameError> {
    if r.bytes("magic", 4)? != MAGIC {
        return Err(FrameError::BadMagic);
    }
    Ok(Message::Hello {
        version: r.u16("version")?,
        name: r.string("name")?,
    })
}

/// A data message: flags (kind, congestion, express; unknown bits refused), timestamp, key,
/// and the payload to the end of the frame.
fn read_data(r: &mut Reader<'_>) -> Result<Data, FrameError> {
    let flags = r.u8("flags")?;
    if flags & !(FLAG_DELETE | FLAG_BLOCK | FLAG_EXPRESS) != 0 {
        return Err(FrameError::BadValue {
            message: r.message,
            field: "flags",
            value: flags as u64,
        });
    }
    Ok(Data {
        kind: if flags & FLAG_DELETE != 0 {
            SampleKind::Delete
        } else {
            SampleKind::Put
        },
        congestion: if flags & FLAG_BLOCK != 0 {
            CongestionControl::Block
        } else {
            CongestionControl::Drop
        },
        express: flags & FLAG_EXPRESS != 0,
        timestamp_ns: r.u64("timestamp")?,
        key: r.string("key")?,
        payload: r.rest(),
    })
}

/// A data message by reference: what a publisher encodes without building a [`Data`].
#[derive(Debug, Clone, Copy)]
pub struct DataRef<'a> {
    pub kind: SampleKind,
    pub congestion: CongestionControl,
    pub express: bool,
    pub timestamp_ns: u64,
    pub key: &'a str,
    pub payload: &'a [u8],
}

impl<'a> DataRef<'a> {
    fn of(d: &'a Data) -> Self {
        DataRef {
            kind: d.kind,
            congestion: d.congestion,
            express: d.express,
            timestamp_ns: d.timestamp_ns,
            key: &d.key,
            payload: &d.payload,
        }
    }

    /// The whole frame of this data message.
    pub fn to_frame(&self, max_frame: usize) -> Result<Bytes, FrameError> {
        let mut out =
            BytesMut::with_capacity(PREFIX_LEN + 12 + self.key.len() + self.payload.len());
        out.put_u32_le(0);
        out.put_u8(tag::DATA);
        put_data_fields(&mut out, self)?;
        let len = out.len() - PREFIX_LEN;
        if len > max_frame {
            return Err(FrameError::TooLarge {
                len,
                max: max_frame,
            });
        }
        out[..PREFIX_LEN].copy_from_slice(&(len as u32).to_le_bytes());
        Ok(out.freeze())
    }
}

/// A data message's fields (after its tag).
fn put_data_fields(out: &mut BytesMut, d: &DataRef<'_>) -> Result<(), FrameError> {
    let mut flags = 0;
    if d.kind == SampleKind::Delete {
        flags |= FLAG_DELETE;
    }
    if d.congestion == CongestionControl::Block {
        flags |= FLAG_BLOCK;
    }
    if d.express {
        flags |= FLAG_EXPRESS;
    }
    out.put_u8(flags);
    out.put_u64_le(d.timestamp_ns);
    put_str(out, "data", "key", d.key)?;
    // The payload runs to the end of the frame.
    out.put_slice(d.payload);
    Ok(())
}

fn put_str(
    out: &mut BytesMut,
    message: &'static str,
    field: &'static str,
    s: &str,
) -> Result<(), FrameError> {
    let len = u16::try_from(s.len()).map_err(|_| FrameError::BadValue {
        message,
        field,
        value: s.len() as u64,
    })?;
    out.put_u16_le(len);
    out.put_slice(s.as_bytes());
    Ok(())
}

/// What a get or a query asks: key expression, parameters, and the optional payload to the
/// end of the frame.
fn put_selector(
    out: &mut BytesMut,
    message: &'static str,
    key: &str,
    parameters: &str,
    payload: &Option<Bytes>,
) -> Result<(), FrameError> {
    put_str(out, message, "key", key)?;
    put_str(out, message, "parameters", parameters)?;
    put_opt_payload(out, payload);
    Ok(())
}

fn put_opt_payload(out: &mut BytesMut, payload: &Option<Bytes>) {
    match payload {
        None => out.put_u8(0),
        Some(p) => {
            out.put_u8(1);
            out.put_slice(p);
        }
    }
}

struct Reader<'a> {
    body: &'a Bytes,
    pos: usize,
    message: &'static str,
}

impl Reader<'_> {
    fn bytes(&mut self, field: &'static str, n: usize) -> Result<&[u8], FrameError> {
        let have = self.body.len() - self.pos;
        if have < n {
            return Err(FrameError::Truncated {
                message: self.message,
                field,
                need: n,
                have,
            });
        }
        let s = &self.body[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn u8(&mut self, field: &'static str) -> Result<u8, FrameError> {
        Ok(self.bytes(field, 1)?[0])
    }
    fn bool(&mut self, field: &'static str) -> Result<bool, FrameError> {
        match self.u8(field)? {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(FrameError::BadValue {
                message: self.message,
                field,
                value: v as u64,
            }),
        }
    }
    fn u16(&mut self, field: &'static str) -> Result<u16, FrameError> {
        let b = self.bytes(field, 2)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    fn u32(&mut self, field: &'static str) -> Result<u32, FrameError> {
        let b = self.bytes(field, 4)?;
        Ok(u32::from_le_bytes(b.try_into().expect("4 bytes")))
    }
    fn u64(&mut self, field: &'static str) -> Result<u64, FrameError> {
        let b = self.bytes(field, 8)?;
        Ok(u64::from_le_bytes(b.try_into().expect("8 bytes")))
    }
    fn string(&mut self, field: &'static str) -> Result<String, FrameError> {
        let len = self.u16(field)? as usize;
        let message = self.message;
        let b = self.bytes(field, len)?;
        std::str::from_utf8(b)
            .map(str::to_string)
            .map_err(|_| FrameError::NotUtf8 { message, field })
    }
    fn rest(&mut self) -> Bytes {
        let b = self.body.slice(self.pos..);
        self.pos = self.body.len();
        b
    }
    fn opt_payload(&mut self) -> Result<Option<Bytes>, FrameError> {
        Ok(if self.bool("has_payload")? {
            Some(self.rest())
        } else {
            None
        })
    }
    fn finish(&self) -> Result<(), FrameError> {
        let extra = self.body.len() - self.pos;
        if extra != 0 {
            return Err(FrameError::Trailing {
                message: self.message,
                extra,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples() -> Vec<Message> {
        vec![
            Message::Hello {
                version: PROTOCOL_VERSION,
                name: "nav".into(),
            },
            Message::Welcome {
                version: 1,
                session_id: 7,
            },
            Message::Refuse {
                reason: "version".into(),
            },
            Message::Declare {
                kind: DeclKind::LivelinessSubscriber,
                id: 3,
                key: "umr/alive/**".into(),
                history: true,
            },
            Message::Undeclare {
                kind: DeclKind::Token,
                id: 9,
            },
            Message::Data(Data {
                kind: SampleKind::Delete,
                congestion: CongestionControl::Block,
                express: true,
                timestamp_ns: 123,
                key: "a/b".into(),
                payload: Bytes::from_static(b"{}"),
            }),
            Message::Get {
                qid: 1,
                liveliness: false,
                timeout_ms: 500,
                key: "umr/kbase/**".into(),
                parameters: "limit=3".into(),
                payload: Some(Bytes::from_static(b"[1]")),
            },
            Message::Query {
                rqid: 44,
                queryable: 2,
                key: "q".into(),
                parameters: String::new(),
                payload: None,
            },
            Message::Reply {
                qid: 44,
                ok: false,
                key: "q".into(),
                payload: Bytes::from_static(b"\"no\""),
            },
            Message::Final { qid: 44 },
            Message::Liveliness {
                sub: 0,
                alive: true,
                key: "umr/alive/nav/r1".into(),
            },
        ]
    }

    #[test]
    fn every_message_round_trips() {
        for msg in samples() {
            let frame = msg.to_frame(DEFAULT_MAX_FRAME).unwrap();
            let len = u32::from_le_bytes(frame[..4].try_into().unwrap()) as usize;
            assert_eq!(len, frame.len() - PREFIX_LEN, "{msg:?}");
            let back = Message::parse(&frame.slice(PREFIX_LEN..)).unwrap();
            assert_eq!(back, msg);
        }
    }

    #[test]
    fn every_truncation_is_an_error_not_a_panic() {
        for msg in samples() {
            let frame = msg.to_frame(DEFAULT_MAX_FRAME).unwrap();
            let body = frame.slice(PREFIX_LEN..);
            // Data and replies end in a payload that may be empty: cutting their payload is
            // not detectable, so cut only into the header.
            let fixed = match &msg {
                Message::Data(d) => body.len() - d.payload.len(),
                Message::Reply { payload, .. } => body.len() - payload.len(),
                Message::Get { payload, .. } | Message::Query { payload, .. } => {
                    body.len() - payload.as_ref().map_or(0, |p| p.len())
                }
                _ => body.len(),
            };
            for cut in 0..fixed {
                assert!(
                    Message::parse(&body.slice(..cut)).is_err(),
                    "{} cut at {cut} parsed",
                    msg.name()
                );
            }
        }
    }

    #[test]
    fn garbage_is_refused_with_a_reason() {
        let err = Message::parse(&Bytes::from_static(b"\xee\x00")).unwrap_err();
        assert_eq!(err, FrameError::UnknownTag { tag: 0xee });
        let err = Message::parse(&Bytes::from_static(b"\x01HTTP/1.1")).unwrap_err();
        assert_eq!(err, FrameError::BadMagic);
        let err = Message::parse(&Bytes::from_static(b"\x33\x01\0\0\0\0\0\0\0\xff")).unwrap_err();
        assert!(
            matches!(err, FrameError::Trailing { extra: 1, .. }),
            "{err}"
        );
        let err = Message::parse(&Bytes::from_static(b"\x03\x02\x00\xff\xfe")).unwrap_err();
        assert!(
            matches!(
                err,
                FrameError::NotUtf8 {
                    field: "reason",
                    ..
                }
            ),
            "{err}"
        );
        let err = Message::parse(&Bytes::from_static(b"\x20\x80\0\0\0\0\0\0\0\0\0\0")).unwrap_err();
        assert!(
            matches!(err, FrameError::BadValue { field: "flags", .. }),
            "{err}"
        );
        assert_eq!(
            Message::parse(&Bytes::new()).unwrap_err(),
            FrameError::Empty
        );
    }

    #[test]
    fn oversized_messages_are_refused_when_encoding() {
        let msg = Message::Data(Data {
            kind: SampleKind::Put,
            congestion: CongestionControl::Drop,
            express: false,
            timestamp_ns: 0,
            key: "k".into(),
            payload: Bytes::from(vec![0u8; 2000]),
        });
        let mut out = BytesMut::new();
        let err = msg.encode(&mut out, 1000).unwrap_err();
        assert!(matches!(err, FrameError::TooLarge { max: 1000, .. }));
        assert!(out.is_empty(), "a refused frame leaves nothing behind");
    }
}
