//! Server-sent events (what `GET /api/events` streams) split into events as the bytes arrive.

/// The server-sent events of a byte stream, split as they arrive (chunks may cut an event, or a
/// line, anywhere).
#[derive(Debug, Default)]
pub struct SseParser {
    buf: String,
    event: String,
    data: Vec<String>,
}

impl SseParser {
    /// Takes the next chunk of the stream; returns every event it completed: (event, data).
    /// An event without an `event:` field is a `message`; comments (`: keep-alive`) are dropped.
    pub fn push(&mut self, chunk: &str) -> Vec<(String, String)> {
        self.buf.push_str(chunk);
        let mut out = Vec::new();
        while let Some(i) = self.buf.find('\n') {
            let line: String = self.buf.drain(..=i).collect();
            let line = line.trim_end_matches(['\n', '\r']);
            if line.is_empty() {
                if !self.data.is_empty() {
                    let event = if self.event.is_empty() {
                        "message".to_string()
                    } else {
                        std::mem::take(&mut self.event)
                    };
                    out.push((event, self.data.join("\n")));
                }
                self.event.clear();
                self.data.clear();
                continue;
            }
            if line.starts_with(':') {
                continue;
            }
            let (field, value) = line.split_once(':').unwrap_or((line, ""));
            let value = value.strip_prefix(' ').unwrap_or(value);
            match field {
                "event" => self.event = value.to_string(),
                "data" => self.data.push(value.to_string()),
                _ => {}
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sse_events_are_split_across_chunks_and_comments_dropped() {
        let mut p = SseParser::default();
        assert!(p.push(": keep-alive\n\nevent: rob").is_empty());
        assert!(p.push("ot\ndata: {\"a\":").is_empty());
        assert_eq!(
            p.push("1}\r\n\r\ndata: x\ndata: y\n\nevent: lagged\ndata:3\n\n"),
            vec![
                ("robot".to_string(), "{\"a\":1}".to_string()),
                ("message".to_string(), "x\ny".to_string()),
                ("lagged".to_string(), "3".to_string()),
            ]
        );
    }
}
