//! A static check of the Aseprite extension's Lua (`lua/**/*.lua`) against
//! the facts that broke it in the real editor (issue 14,
//! `../shared/notes/aseprite-facts.md`), so that a regression fails here even
//! where the fake Aseprite would let it through.
//!
//! The rule, file by file (comments are ignored, string literals are kept):
//!
//! 1. No `os.exit` and no `os.tmpname` anywhere: Aseprite replaces both with a
//!    function that raises `unsupported function 'exit'`. A batch script
//!    fails with `error(msg, 0)`.
//! 2. `json.decode` is called only in `pixtween/glue.lua`, only inside
//!    `read_json`, and `read_json` passes what it decoded through `to_plain`,
//!    the one conversion helper: the real `json.decode` gives userdata, never
//!    tables, and `to_plain` turns it into plain Lua tables once, at the
//!    boundary.
//! 3. The files that talk to Aseprite (`extension.lua`, `batch.lua`,
//!    `pixtween/glue.lua`, `pixtween/load.lua`) compare no value with
//!    `"table"` or `"userdata"` (a `type(x) == "table"` test) except inside
//!    `to_plain`: there every value comes from the API (userdata) or from
//!    `json.decode` (userdata), so such a test is always false in the editor.
//! 4. The pure modules (every other `pixtween/*.lua`) do not touch the API or
//!    `json` at all (no `app`, `json`, `Image`, `Sprite`, ...): what they get
//!    comes through `glue.lua`, already converted, so their own `type(x) ==
//!    "table"` tests are about plain tables.
//! 5. Every call Aseprite guards with a permission prompt (`io.open`,
//!    `io.lines`, `os.remove`, `os.rename`, `os.execute`, `io.popen`,
//!    `Image{fromFile=}`, `:saveAs`, `app.open`, `app.fs.makeDirectory`,
//!    `makeAllDirectories`, `removeDirectory`) is made from `glue.lua` only:
//!    the question is asked per Lua file, so one file means one read and one
//!    write question for the user.
//!
//! What it cannot see: an API object that `glue.lua` hands to a pure module
//! which then tests it with `type(x) == "table"` (glue passes the pure modules
//! names, numbers and tables it builds itself; the end-to-end tests under the
//! fake, whose API objects are userdata, catch the rest).

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test: unwrap is the assertion

use std::path::{Path, PathBuf};

fn lua_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("lua")
}

fn lua_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            lua_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "lua") {
            out.push(p);
        }
    }
}

/// The source with every comment replaced by spaces (newlines kept, so line
/// numbers stay); string literals left as they are, or with `blank_strings`
/// blanked too (their quotes kept).
fn strip(src: &str, blank_strings: bool) -> String {
    let b = src.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    // `[[`, `[=[`, ... at i: the number of `=`, if it opens a long bracket
    let long_open = |i: usize| -> Option<usize> {
        if b.get(i) != Some(&b'[') {
            return None;
        }
        let mut j = i + 1;
        while b.get(j) == Some(&b'=') {
            j += 1;
        }
        (b.get(j) == Some(&b'[')).then_some(j - i - 1)
    };
    let long_end = |from: usize, level: usize| -> usize {
        let close = format!("]{}]", "=".repeat(level));
        src[from..]
            .find(&close)
            .map_or(b.len(), |k| from + k + close.len())
    };
    let blank = |out: &mut Vec<u8>, s: &[u8]| {
        out.extend(s.iter().map(|&c| if c == b'\n' { b'\n' } else { b' ' }));
    };
    while i < b.len() {
        let c = b[i];
        if c == b'-' && b.get(i + 1) == Some(&b'-') {
            let end = match long_open(i + 2) {
                Some(level) => long_end(i + 2, level),
                None => src[i..].find('\n').map_or(b.len(), |k| i + k),
            };
            blank(&mut out, &b[i..end]);
            i = end;
        } else if c == b'"' || c == b'\'' {
            let mut j = i + 1;
            while j < b.len() && b[j] != c && b[j] != b'\n' {
                j += if b[j] == b'\\' { 2 } else { 1 };
            }
            let closed = j < b.len() && b[j] == c;
            let end = if closed { j + 1 } else { j.min(b.len()) };
            if blank_strings {
                out.push(c);
                blank(&mut out, &b[i + 1..if closed { j } else { end }]);
                if closed {
                    out.push(c);
                }
            } else {
                out.extend_from_slice(&b[i..end]);
            }
            i = end;
        } else if let Some(level) = long_open(i) {
            let end = long_end(i, level);
            if blank_strings {
                blank(&mut out, &b[i..end]);
            } else {
                out.extend_from_slice(&b[i..end]);
            }
            i = end;
        } else {
            out.push(c);
            i += 1;
        }
    }
    String::from_utf8(out).unwrap()
}

/// Lines `start..=end` (1-based) of the top-level function whose header line
/// starts with `header` (it ends at the first line that is exactly `end`).
fn function_lines(code: &str, header: &str) -> Option<(usize, usize)> {
    let lines: Vec<&str> = code.lines().collect();
    let start = lines.iter().position(|l| l.starts_with(header))?;
    let end = (start..lines.len()).find(|&k| lines[k].trim_end() == "end")?;
    Some((start + 1, end + 1))
}

fn is_ident(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

/// 1-based line numbers where `needle` occurs as a whole word (not part of a
/// longer identifier on either side, nor after a `.` or `:`).
fn occurrences(code: &str, needle: &str) -> Vec<usize> {
    let b = code.as_bytes();
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(k) = code[from..].find(needle) {
        let at = from + k;
        let end = at + needle.len();
        let first = needle.as_bytes()[0];
        let last = needle.as_bytes()[needle.len() - 1];
        let before_ok = at == 0
            || !is_ident(first)
            || !(is_ident(b[at - 1]) || b[at - 1] == b'.' || b[at - 1] == b':');
        let after_ok = end >= b.len() || !is_ident(last) || !is_ident(b[end]);
        if before_ok && after_ok {
            out.push(code[..at].matches('\n').count() + 1);
        }
        from = end;
    }
    out
}

/// Lines holding a comparison with the string "table" or "userdata".
fn type_comparisons(code: &str) -> Vec<usize> {
    let mut out = Vec::new();
    for (n, line) in code.lines().enumerate() {
        let compact: String = line.chars().filter(|c| !c.is_whitespace()).collect();
        let hit = ["table", "userdata"].iter().any(|t| {
            ["\"", "'"].iter().any(|q| {
                let lit = format!("{q}{t}{q}");
                compact.contains(&format!("=={lit}"))
                    || compact.contains(&format!("~={lit}"))
                    || compact.contains(&format!("{lit}=="))
                    || compact.contains(&format!("{lit}~="))
            })
        });
        if hit {
            out.push(n + 1);
        }
    }
    out
}

const API_FILES: [&str; 4] = [
    "extension.lua",
    "batch.lua",
    "pixtween/glue.lua",
    "pixtween/load.lua",
];

/// Names a pure module must not use: the Aseprite API and `json`.
const API_NAMES: [&str; 14] = [
    "app",
    "json",
    "Image",
    "Sprite",
    "Dialog",
    "Timer",
    "Color",
    "Point",
    "Rectangle",
    "Size",
    "ImageSpec",
    "ColorMode",
    "RangeType",
    "SpriteSheetType",
];

/// Calls Aseprite guards with a permission prompt.
const GUARDED: [&str; 14] = [
    "io.open",
    "io.lines",
    "io.popen",
    "io.input",
    "io.output",
    "os.remove",
    "os.rename",
    "os.execute",
    "fromFile",
    ":saveAs",
    "app.open",
    "makeDirectory",
    "makeAllDirectories",
    "removeDirectory",
];

/// The violations of the rule (see the module doc) in the files under `dir`.
fn violations(dir: &Path) -> Vec<String> {
    let mut files = Vec::new();
    lua_files(dir, &mut files);
    assert!(
        files.len() >= 5,
        "expected the extension's Lua files in {}",
        dir.display()
    );
    let mut bad = Vec::new();
    for path in &files {
        let rel = path
            .strip_prefix(dir)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        let text = std::fs::read_to_string(path).unwrap();
        // with string literals (for check 3) and without (for the others)
        let literal = strip(&text, false);
        let code = strip(&text, true);
        let is_glue = rel == "pixtween/glue.lua";
        let is_api = API_FILES.contains(&rel.as_str());
        // 1. os.exit / os.tmpname
        for f in ["os.exit", "os.tmpname"] {
            for l in occurrences(&code, f) {
                bad.push(format!(
                    "{rel}:{l}: {f} (Aseprite removes it: it raises \"unsupported function\")"
                ));
            }
        }
        // 2. json.decode only in glue.read_json, which converts with to_plain
        let read_json = function_lines(&code, "local function read_json(");
        for l in occurrences(&code, "json.decode") {
            let inside = is_glue && read_json.is_some_and(|(a, b)| l >= a && l <= b);
            if !inside {
                bad.push(format!(
                    "{rel}:{l}: json.decode outside glue.lua's read_json (it returns userdata: convert it there with to_plain)"
                ));
            }
        }
        if is_glue {
            match read_json {
                Some((a, b)) => {
                    let body: Vec<&str> = code.lines().skip(a - 1).take(b - a + 1).collect();
                    if !body.join("\n").contains("to_plain(") {
                        bad.push(format!(
                            "{rel}:{a}: read_json does not convert what json.decode gives with to_plain"
                        ));
                    }
                }
                None => bad.push(format!("{rel}: no `local function read_json(`")),
            }
        }
        // 3. no "table"/"userdata" comparisons in the API files outside to_plain
        if is_api {
            let helper = if is_glue {
                function_lines(&code, "local function to_plain(")
            } else {
                None
            };
            for l in type_comparisons(&literal) {
                if !helper.is_some_and(|(a, b)| l >= a && l <= b) {
                    bad.push(format!(
                        "{rel}:{l}: a type(...) == \"table\" test on a value from Aseprite or json.decode (userdata in the editor; convert with glue's to_plain)"
                    ));
                }
            }
        } else {
            // 4. pure modules do not touch the API
            for name in API_NAMES {
                for l in occurrences(&code, name) {
                    bad.push(format!(
                        "{rel}:{l}: {name}: a pure module must not use the Aseprite API (go through glue.lua)"
                    ));
                }
            }
        }
        // 5. every guarded call in glue.lua only
        if !is_glue {
            for g in GUARDED {
                for l in occurrences(&code, g) {
                    bad.push(format!(
                        "{rel}:{l}: {g} asks the user for permission: make it from glue.lua only (one file, one question)"
                    ));
                }
            }
        }
    }
    bad
}

#[test]
fn the_extension_follows_the_real_editors_rules() {
    let bad = violations(&lua_dir());
    assert!(
        bad.is_empty(),
        "lua/ breaks the rule of tests/lua_static.rs:\n{}",
        bad.join("\n")
    );
}

/// The checker itself: each kind of violation is found, comments and strings
/// do not count.
#[test]
fn the_checker_finds_each_kind_of_violation() {
    let dir = std::env::temp_dir().join(format!("pixtween-lua-static-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("pixtween")).unwrap();
    let write = |rel: &str, text: &str| std::fs::write(dir.join(rel), text).unwrap();
    write(
        "batch.lua",
        "-- never os.exit here\nprint(\"os.exit in a string\")\nos.exit(1)\n",
    );
    write(
        "extension.lua",
        "local v = G.thing()\nif type(v) == 'table' then end\n--[[ type(v) == \"table\" ]]\n",
    );
    write(
        "pixtween/glue.lua",
        "local function to_plain(v)\n  if type(v) == \"userdata\" then return v end\nend\n\n\
         local function read_json(s)\n  return json.decode(s)\nend\n\nlocal t = os.tmpname()\n",
    );
    write("pixtween/load.lua", "return 1\n");
    write(
        "pixtween/pure.lua",
        "local d = json.decode(s)\nlocal f = io.open(p)\nlocal ok = my_app.x\nreturn app.sprite\n",
    );
    let bad = violations(&dir);
    let _ = std::fs::remove_dir_all(&dir);
    let want = [
        "batch.lua:3: os.exit",
        "extension.lua:2: a type(...) == \"table\" test",
        "pixtween/glue.lua:9: os.tmpname",
        "pixtween/glue.lua:5: read_json does not convert",
        "pixtween/pure.lua:1: json.decode outside",
        "pixtween/pure.lua:1: json:",
        "pixtween/pure.lua:2: io.open asks",
        "pixtween/pure.lua:4: app:",
    ];
    for w in want {
        assert!(
            bad.iter().any(|b| b.starts_with(w)),
            "{w:?} not found in {bad:#?}"
        );
    }
    assert_eq!(bad.len(), want.len(), "{bad:#?}");
}
