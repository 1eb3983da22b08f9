//! Standard output for commands that print results: buffered, and quiet when the reader goes
//! away (`polydem query … | head -1` ends with success, not a broken-pipe panic).

use std::io::{BufWriter, ErrorKind, StdoutLock, Write};

/// Buffered standard output that remembers the first write error.
pub struct Out {
    writer: BufWriter<StdoutLock<'static>>,
    error: Option<std::io::Error>,
}

impl Default for Out {
    fn default() -> Self {
        Self {
            writer: BufWriter::new(std::io::stdout().lock()),
            error: None,
        }
    }
}

impl Out {
    /// Write `text`; `false` once writing has failed (stop producing output then).
    pub fn write(&mut self, text: &str) -> bool {
        if self.error.is_none() {
            if let Err(e) = self.writer.write_all(text.as_bytes()) {
                self.error = Some(e);
            }
        }
        self.error.is_none()
    }

    /// Flush. A reader that closed the pipe early is not an error; any other write failure is.
    pub fn finish(mut self) -> anyhow::Result<()> {
        if self.error.is_none() {
            if let Err(e) = self.writer.flush() {
                self.error = Some(e);
            }
        }
        match self.error {
            None => Ok(()),
            Some(e) if e.kind() == ErrorKind::BrokenPipe => Ok(()),
            Some(e) => Err(anyhow::Error::new(e).context("writing to standard output")),
        }
    }
}
