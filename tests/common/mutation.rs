//! Seeded mutations of text — scenario files, option values — for the property tests.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Values that break numbers, strings and names in interesting ways.
pub const NASTY: &[&str] = &[
    "0",
    "-1",
    "1e309",
    "NaN",
    "inf",
    "-inf",
    "18446744073709551616",
    "18446744073709551615",
    "100000000000",
    "4294967296",
    "0.0",
    "-0.0",
    "\"\"",
    "\"../x\"",
    "\"/abs\"",
    "\"a\\\"b\"",
    "\"\u{feff}\"",
    "[]",
    "()",
    "None",
    "Some(1)",
    "true",
    "Episodes(0)",
    "Steps(1)",
    "WallTime(NaN)",
    "WallTimeOf(\"nope\")",
    "Encode(\"nope\")",
    "\"frames\"",
    "\"vae\"",
    "\"abstract\"",
    "\"ground\"",
    "\"train\"",
    "Random",
    "Dqn()",
    "CartPole()",
];

/// Characters inserted at random places.
pub const CHARS: &[char] = &[
    '(', ')', '[', ']', '{', '}', ',', ':', '"', '\'', '/', '*', '\\', '#', '!', '.', '-', '0',
    '9', 'e', 'x', ' ', '\n', '\u{feff}', 'é', '\0',
];

/// One mutation of `text`: a span deleted or duplicated, a character inserted, the text cut, a
/// token replaced by a [`NASTY`] value, two lines swapped, a byte-order mark put in front, or two
/// of these.
pub fn mutate(text: &str, rng: &mut ChaCha8Rng) -> String {
    let chars: Vec<char> = text.chars().collect();
    let n = chars.len().max(1);
    let at = rng.gen_range(0..n);
    let span = rng.gen_range(1..=16usize).min(n - at);
    let mut out: Vec<char> = chars.clone();
    match rng.gen_range(0..9) {
        // Delete a span.
        0 => {
            out.drain(at..at + span);
        }
        // Insert a character.
        1 => out.insert(at, CHARS[rng.gen_range(0..CHARS.len())]),
        // Duplicate a span.
        2 => {
            let copy: Vec<char> = chars[at..at + span].to_vec();
            out.splice(at..at, copy);
        }
        // Truncate.
        3 => out.truncate(at),
        // Replace a token (a run of word characters) with a nasty value.
        4 | 5 => {
            let word = |c: &char| c.is_alphanumeric() || matches!(c, '_' | '.' | '-' | '"');
            let start = (0..=at).rev().take_while(|&i| word(&chars[i])).last();
            if let Some(start) = start {
                let end = (start..chars.len())
                    .take_while(|&i| word(&chars[i]))
                    .last()
                    .map_or(start, |e| e + 1);
                let nasty: Vec<char> = NASTY[rng.gen_range(0..NASTY.len())].chars().collect();
                out.splice(start..end, nasty);
            } else {
                out.insert(at, '9');
            }
        }
        // Swap two lines.
        6 => {
            let mut lines: Vec<&str> = text.lines().collect();
            if lines.len() > 1 {
                let (a, b) = (rng.gen_range(0..lines.len()), rng.gen_range(0..lines.len()));
                lines.swap(a, b);
            }
            return lines.join("\n");
        }
        // A byte-order mark in front.
        7 => out.insert(0, '\u{feff}'),
        // Two mutations at once.
        _ => return mutate(&mutate(text, rng), rng),
    }
    out.into_iter().collect()
}
