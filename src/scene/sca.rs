//! The `.sca` text format (grammar §9).
use super::parser::{FileParser, PResult};

impl<'a, 'c> FileParser<'a, 'c> {
    pub(super) fn parse_sca(&mut self) -> PResult<()> {
        Err(self.err_at(1, 1, ".sca support is being built"))
    }
}
