//! The SUNDIALS version this program was built against (Debian's headers, the library it links;
//! `mod.rs` asserts the major version is 6 at compile time).

/// The version string, e.g. "6.4.1".
pub fn version() -> &'static str {
    let bytes: &'static [u8] = sundials_sys::SUNDIALS_VERSION;
    let text = bytes.strip_suffix(&[0]).unwrap_or(bytes);
    std::str::from_utf8(text).unwrap_or("unknown")
}

#[cfg(test)]
mod tests {
    #[test]
    fn linked_major_version_is_6() {
        assert!(super::version().starts_with("6."), "{}", super::version());
    }
}
