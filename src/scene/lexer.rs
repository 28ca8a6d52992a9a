//! The Sunflow tokenizer (`system/Parser.java`), byte-based and allocation-free.
//!
//! Rules, exactly as Sunflow applies them line by line:
//! - `\n`, `\r\n` and a bare `\r` end a line; an open quote ends with its line.
//! - At a token boundary (nothing collected yet), `%` or `#` comments out the
//!   rest of the line, even right after an opening quote.
//! - `"` toggles quoting and always ends the current token; quoted and bare
//!   tokens are indistinguishable afterwards, and `""` yields no token.
//! - Whitespace (Java `Character.isWhitespace`, ASCII subset) separates tokens
//!   outside quotes. Non-ASCII bytes are ordinary token bytes.
//! - The tokens `/*` … `*/` (each standing alone) delimit a block comment.
//!
//! Every token is a contiguous slice of the source (a quote always splits), so
//! tokens borrow the input and the hot path never allocates.

/// One token: its bytes and where it starts (1-based line, 1-based byte column).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Token<'a> {
    pub text: &'a [u8],
    pub line: u32,
    pub column: u32,
}

impl<'a> Token<'a> {
    pub fn is(&self, kw: &str) -> bool {
        self.text == kw.as_bytes()
    }
    /// The token as text (invalid UTF-8 replaced, as Java's decoder would).
    pub fn string(&self) -> String {
        String::from_utf8_lossy(self.text).into_owned()
    }
}

/// Java's `Character.isWhitespace` restricted to ASCII (line ends are handled
/// separately).
#[inline]
const fn is_space(c: u8) -> bool {
    matches!(c, b' ' | b'\t' | 0x0B | 0x0C | 0x1C..=0x1F)
}

/// Bytes that end a bare token: whitespace, quotes and line ends.
const ENDS_BARE: [bool; 256] = {
    let mut t = [false; 256];
    let mut c = 0;
    while c < 256 {
        t[c] =
            is_space(c as u8) || c == b'"' as usize || c == b'\n' as usize || c == b'\r' as usize;
        c += 1;
    }
    t
};

pub struct Lexer<'a> {
    src: &'a [u8],
    pos: usize,
    line: u32,
    line_start: usize,
    in_quotes: bool,
    peeked: Option<Option<Token<'a>>>,
    /// Where the last token returned by `next` started (for messages).
    last: (u32, u32),
}

impl<'a> Lexer<'a> {
    pub fn new(src: &'a [u8]) -> Lexer<'a> {
        // A UTF-8 byte-order mark is not part of the first token.
        let pos = if src.starts_with(&[0xEF, 0xBB, 0xBF]) {
            3
        } else {
            0
        };
        Lexer {
            src,
            pos,
            line: 1,
            line_start: pos,
            in_quotes: false,
            peeked: None,
            last: (1, 1),
        }
    }

    /// Line and column just past the input (for "found end of file").
    pub fn end_position(&self) -> (u32, u32) {
        let mut line = 1u32;
        let mut col = 1u32;
        let mut i = 0;
        let s = self.src;
        while i < s.len() {
            match s[i] {
                b'\n' => {
                    line += 1;
                    col = 1;
                }
                b'\r' => {
                    line += 1;
                    col = 1;
                    if i + 1 < s.len() && s[i + 1] == b'\n' {
                        i += 1;
                    }
                }
                _ => col += 1,
            }
            i += 1;
        }
        (line, col)
    }

    /// Bytes not yet tokenized.
    pub fn remaining(&self) -> usize {
        self.src.len() - self.pos
    }

    /// Position of the most recently returned token.
    pub fn last_position(&self) -> (u32, u32) {
        self.last
    }

    #[inline]
    fn new_line(&mut self) {
        self.line += 1;
        self.line_start = self.pos;
        self.in_quotes = false;
    }

    /// The next raw token (block comments not yet removed).
    #[inline]
    fn raw(&mut self) -> Option<Token<'a>> {
        let s = self.src;
        let n = s.len();
        while self.pos < n {
            let c = s[self.pos];
            match c {
                b'\n' => {
                    self.pos += 1;
                    self.new_line();
                }
                b'\r' => {
                    self.pos += 1;
                    if self.pos < n && s[self.pos] == b'\n' {
                        self.pos += 1;
                    }
                    self.new_line();
                }
                b'"' => {
                    self.in_quotes = !self.in_quotes;
                    self.pos += 1;
                }
                b'%' | b'#' => {
                    // Comment to the end of the line (the line end itself is
                    // handled by the loop).
                    while self.pos < n && s[self.pos] != b'\n' && s[self.pos] != b'\r' {
                        self.pos += 1;
                    }
                }
                _ if !self.in_quotes && is_space(c) => self.pos += 1,
                _ => {
                    let start = self.pos;
                    let mut i = start + 1;
                    if self.in_quotes {
                        while i < n && !matches!(s[i], b'"' | b'\n' | b'\r') {
                            i += 1;
                        }
                    } else {
                        while i < n && !ENDS_BARE[s[i] as usize] {
                            i += 1;
                        }
                    }
                    self.pos = i;
                    return Some(Token {
                        text: &s[start..i],
                        line: self.line,
                        column: (start - self.line_start + 1) as u32,
                    });
                }
            }
        }
        None
    }

    /// The next token with block comments skipped; `None` at end of input
    /// (including inside an unterminated block comment).
    #[inline]
    fn fetch(&mut self) -> Option<Token<'a>> {
        loop {
            let t = self.raw()?;
            if t.text == b"/*" {
                loop {
                    let u = self.raw()?;
                    if u.text == b"*/" {
                        break;
                    }
                }
            } else {
                return Some(t);
            }
        }
    }

    #[inline]
    #[allow(clippy::should_implement_trait)]
    pub fn next(&mut self) -> Option<Token<'a>> {
        let t = match self.peeked.take() {
            Some(t) => t,
            None => self.fetch(),
        };
        if let Some(t) = &t {
            self.last = (t.line, t.column);
        }
        t
    }

    #[inline]
    pub fn peek(&mut self) -> Option<Token<'a>> {
        if self.peeked.is_none() {
            self.peeked = Some(self.fetch());
        }
        self.peeked.unwrap()
    }

    /// Sunflow's `peekNextToken(kw)`: consume the next token only if it is `kw`.
    #[inline]
    pub fn accept(&mut self, kw: &str) -> bool {
        match self.peek() {
            Some(t) if t.is(kw) => {
                self.next();
                true
            }
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toks(s: &str) -> Vec<String> {
        let mut l = Lexer::new(s.as_bytes());
        let mut v = Vec::new();
        while let Some(t) = l.next() {
            v.push(t.string());
        }
        v
    }

    #[test]
    fn sunflow_rules() {
        assert_eq!(toks("a b\tc"), ["a", "b", "c"]);
        assert_eq!(toks("foo#bar baz"), ["foo#bar", "baz"]);
        assert_eq!(toks("foo #bar baz\nx"), ["foo", "x"]);
        assert_eq!(toks("x % c\r\ny\rz"), ["x", "y", "z"]);
        assert_eq!(toks("\"sRGB nonlinear\" 1"), ["sRGB nonlinear", "1"]);
        assert_eq!(toks("abc\"def\"ghi"), ["abc", "def", "ghi"]);
        assert_eq!(toks("name \"\" x"), ["name", "x"]);
        assert_eq!(toks("\"#1\" x\ny"), ["y"]);
        assert_eq!(toks("a /* b\nc */ d"), ["a", "d"]);
        assert_eq!(toks("a /*x*/ d"), ["a", "/*x*/", "d"]);
        assert_eq!(toks("a /* b\n% */\n*/ e"), ["a", "e"]);
        assert_eq!(toks("\"open quote\nnext"), ["open quote", "next"]);
        assert_eq!(toks("\" lead\""), [" lead"]);
        assert_eq!(toks("a\\b c:\\d"), ["a\\b", "c:\\d"]);
    }

    #[test]
    fn positions() {
        let mut l = Lexer::new(b"ab\r\n  cd\ref");
        let t = l.next().unwrap();
        assert_eq!((t.line, t.column), (1, 1));
        let t = l.next().unwrap();
        assert_eq!((t.line, t.column), (2, 3));
        let t = l.next().unwrap();
        assert_eq!((t.line, t.column), (3, 1));
        assert_eq!(l.end_position(), (3, 3));
    }
}
