#pragma once
/// @file
/// File names and other byte strings as JSON text. A Linux path is any byte string without NUL,
/// but a JSON string is Unicode (RFC 8259 Sect. 8.1: UTF-8 on the wire), so a name that is not
/// UTF-8 (`o\xff`, a Latin-1 file name) cannot be echoed as it is, and nlohmann::json throws
/// "invalid UTF-8 byte" when it dumps one. PathForJson is the one mapping every JSON writer uses
/// for a name: it never throws and it is reversible (PathFromJson).
///
/// The escape, as GNU `ls --quoting-style=escape` and Python's "backslashreplace" write it:
///   - every byte that does not belong to a well-formed UTF-8 sequence (RFC 3629: no overlong
///     forms, no surrogates, nothing above U+10FFFF) becomes the four characters `\xHH`
///     (lower-case hex);
///   - a backslash becomes `\\`, so that a name holding the text `\xff` stays apart from one
///     holding the byte 0xff;
///   - everything else (all of valid UTF-8 but the backslash) is written unchanged.
/// A name that is valid UTF-8 without a backslash (every shipped name) is its own image.

#include <string>

namespace epc {

/// `bytes` as valid UTF-8, escaped as described above. Never throws (but for std::bad_alloc).
std::string PathForJson(const std::string& bytes);

/// The inverse of PathForJson: PathFromJson(PathForJson(s)) == s for every byte string s.
/// @throws std::invalid_argument for text PathForJson cannot have written (a lone backslash, a
///   `\x` without two hex digits, another escape).
std::string PathFromJson(const std::string& text);

}  // namespace epc
