//! Fixed-capacity UTF-8 text for messages: mode names, parameter names, trajectory specs,
//! refusal reasons.

use iceoryx2::prelude::ZeroCopySend;

/// Bytes a [`Text`] holds.
pub const TEXT_CAPACITY: usize = 1024;

/// UTF-8 text of at most [`TEXT_CAPACITY`] bytes, stored inline.
#[repr(C)]
#[derive(Clone, Copy, ZeroCopySend)]
pub struct Text {
    len: u32,
    bytes: [u8; TEXT_CAPACITY],
}

impl Text {
    /// Empty text.
    pub const EMPTY: Text = Text {
        len: 0,
        bytes: [0; TEXT_CAPACITY],
    };

    /// `text`, or `None` when it does not fit.
    pub fn new(text: &str) -> Option<Text> {
        (text.len() <= TEXT_CAPACITY).then(|| Text::truncated(text))
    }

    /// `text`, cut at the last character boundary that fits.
    pub fn truncated(text: &str) -> Text {
        let mut end = text.len().min(TEXT_CAPACITY);
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        let mut bytes = [0; TEXT_CAPACITY];
        bytes[..end].copy_from_slice(&text.as_bytes()[..end]);
        Text {
            len: end as u32,
            bytes,
        }
    }

    /// The text; a corrupted length or invalid UTF-8 from a peer gives what is valid of it.
    pub fn as_str(&self) -> &str {
        let bytes = &self.bytes[..(self.len as usize).min(TEXT_CAPACITY)];
        match std::str::from_utf8(bytes) {
            Ok(text) => text,
            Err(e) => std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or(""),
        }
    }
}

impl std::fmt::Debug for Text {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}", self.as_str())
    }
}

impl PartialEq for Text {
    fn eq(&self, other: &Self) -> bool {
        self.as_str() == other.as_str()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_truncation_on_a_char_boundary() {
        assert_eq!(Text::new("mode pid").unwrap().as_str(), "mode pid");
        let long = "é".repeat(TEXT_CAPACITY); // 2 bytes each
        assert!(Text::new(&long).is_none());
        let cut = Text::truncated(&long);
        assert_eq!(cut.as_str().len(), TEXT_CAPACITY);
        assert!(cut.as_str().chars().all(|c| c == 'é'));
        let odd = format!("a{long}");
        assert_eq!(Text::truncated(&odd).as_str().len(), TEXT_CAPACITY - 1);
    }
}
