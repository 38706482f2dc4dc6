//! Native helpers the fake Aseprite (`tests/lua_fake/app.lua`) needs from
//! Rust: API objects and decoded JSON as userdata (as the real editor hands
//! them out), PNG read/write (RGBA and 8-bit indexed), GIF write, folders.
//! Shared by the Lua test files with `#[path = "lua_fake/native.rs"] mod native;`.
//!
//! Two userdata types stand for what plain Lua cannot make:
//! - [`Proxy`]: an API object (sprite, layer, cel, frame, ...). The fake keeps
//!   each object's state in a Lua table and hands out a *new* proxy for it on
//!   every access (`N.proxy(state, class)`), as the real editor does
//!   (transcript 07): `==` compares what the proxies stand for, `rawequal` and
//!   table keys do not.
//! - [`JsonObj`]: what `json.decode` returns for every value (transcript 06,
//!   15): `v.key`, `v[i]`, `#v`, `ipairs` over arrays, `pairs` over objects
//!   (over an array it yields nothing), `tostring` gives the JSON text;
//!   `next` and the table library refuse it.
#![allow(dead_code)]

use mlua::{
    AnyUserData, Function, Lua, MetaMethod, MultiValue, Table, UserData, UserDataMethods, Value,
};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::rc::Rc;

/// An API object of the fake: its state table and its class (a Lua table with
/// `name`, `index(state, key, self)`, `newindex(state, key, value, self)` and
/// optionally `eq(a, b)` and `len(state)`).
struct Proxy {
    state: Table,
    class: Table,
}

impl Proxy {
    fn parts(ud: &AnyUserData) -> mlua::Result<(Table, Table)> {
        let p = ud.borrow::<Proxy>()?;
        Ok((p.state.clone(), p.class.clone()))
    }
}

impl UserData for Proxy {
    fn add_methods<M: UserDataMethods<Self>>(m: &mut M) {
        m.add_meta_function(MetaMethod::Index, |_, (ud, key): (AnyUserData, Value)| {
            let (state, class) = Proxy::parts(&ud)?;
            let f: Function = class.get("index")?;
            f.call::<MultiValue>((state, key, ud))
        });
        m.add_meta_function(
            MetaMethod::NewIndex,
            |_, (ud, key, value): (AnyUserData, Value, Value)| {
                let (state, class) = Proxy::parts(&ud)?;
                let f: Function = class.get("newindex")?;
                f.call::<()>((state, key, value, ud))
            },
        );
        m.add_meta_function(MetaMethod::Eq, |_, (a, b): (AnyUserData, AnyUserData)| {
            let (Ok((sa, ca)), Ok((sb, cb))) = (Proxy::parts(&a), Proxy::parts(&b)) else {
                return Ok(false);
            };
            if ca != cb {
                return Ok(false);
            }
            match ca.get::<Option<Function>>("eq")? {
                Some(f) => f.call::<bool>((sa, sb)),
                None => Ok(sa == sb),
            }
        });
        m.add_meta_function(MetaMethod::Len, |_, ud: AnyUserData| {
            let (state, class) = Proxy::parts(&ud)?;
            match class.get::<Option<Function>>("len")? {
                Some(f) => f.call::<Value>(state),
                None => Err(mlua::Error::runtime(
                    "attempt to get length of a userdata value",
                )),
            }
        });
        m.add_meta_function(MetaMethod::ToString, |_, ud: AnyUserData| {
            let (_, class) = Proxy::parts(&ud)?;
            let name: String = class.get("name")?;
            Ok(format!("{name}: fake"))
        });
    }
}

/// A decoded JSON value, shared cheaply between the userdata that show parts of it.
#[derive(Clone, PartialEq, Debug)]
enum J {
    Null,
    Bool(bool),
    Num(f64),
    Str(Rc<str>),
    Arr(Rc<Vec<J>>),
    Obj(Rc<BTreeMap<String, J>>),
}

impl J {
    fn from_serde(v: &serde_json::Value) -> J {
        match v {
            serde_json::Value::Null => J::Null,
            serde_json::Value::Bool(b) => J::Bool(*b),
            serde_json::Value::Number(n) => J::Num(n.as_f64().unwrap_or(f64::NAN)),
            serde_json::Value::String(s) => J::Str(Rc::from(s.as_str())),
            serde_json::Value::Array(a) => J::Arr(Rc::new(a.iter().map(J::from_serde).collect())),
            serde_json::Value::Object(o) => J::Obj(Rc::new(
                o.iter()
                    .map(|(k, x)| (k.clone(), J::from_serde(x)))
                    .collect(),
            )),
        }
    }

    /// The JSON text as json11 (Aseprite's JSON library) dumps it: `", "` and
    /// `": "` separators, keys sorted, numbers with `%.17g`.
    fn dump(&self, out: &mut String) {
        match self {
            J::Null => out.push_str("null"),
            J::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
            J::Num(x) => out.push_str(&fmt_g17(*x)),
            J::Str(s) => dump_str(s, out),
            J::Arr(a) => {
                out.push('[');
                for (i, x) in a.iter().enumerate() {
                    if i > 0 {
                        out.push_str(", ");
                    }
                    x.dump(out);
                }
                out.push(']');
            }
            J::Obj(o) => {
                out.push('{');
                for (i, (k, x)) in o.iter().enumerate() {
                    if i > 0 {
                        out.push_str(", ");
                    }
                    dump_str(k, out);
                    out.push_str(": ");
                    x.dump(out);
                }
                out.push('}');
            }
        }
    }

    fn to_text(&self) -> String {
        let mut s = String::new();
        self.dump(&mut s);
        s
    }
}

/// printf's `%.17g`, which json11 writes numbers with (non-finite: `null`).
pub fn fmt_g17(x: f64) -> String {
    if !x.is_finite() {
        return "null".into();
    }
    if x == 0.0 {
        return if x.is_sign_negative() {
            "-0".into()
        } else {
            "0".into()
        };
    }
    let sci = format!("{x:.16e}");
    let (mant, exp) = sci.split_once('e').unwrap_or((&sci, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    let strip = |s: &str| -> String {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s.to_string()
        }
    };
    if !(-4..17).contains(&exp) {
        format!(
            "{}e{}{:02}",
            strip(mant),
            if exp < 0 { '-' } else { '+' },
            exp.abs()
        )
    } else {
        strip(&format!("{:.*}", (16 - exp) as usize, x))
    }
}

fn dump_str(s: &str, out: &mut String) {
    out.push('"');
    for ch in s.chars() {
        match ch {
            '\\' => out.push_str("\\\\"),
            '"' => out.push_str("\\\""),
            '\u{8}' => out.push_str("\\b"),
            '\u{c}' => out.push_str("\\f"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            '\u{2028}' => out.push_str("\\u2028"),
            '\u{2029}' => out.push_str("\\u2029"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
}

/// What `json.decode` returns, for every JSON value (transcripts 06 and 15).
struct JsonObj(J);

fn push_json(lua: &Lua, v: &J) -> mlua::Result<Value> {
    Ok(match v {
        J::Null => Value::Nil,
        J::Bool(b) => Value::Boolean(*b),
        J::Num(x) => Value::Number(*x),
        J::Str(s) => Value::String(lua.create_string(s.as_bytes())?),
        J::Arr(_) | J::Obj(_) => Value::UserData(lua.create_userdata(JsonObj(v.clone()))?),
    })
}

/// `lua_tointeger` in a Lua built with `LUA_FLOORN2I=F2Ifloor` (transcript 13): floats floor.
fn lua_to_integer(lua: &Lua, v: &Value) -> Option<i64> {
    match v {
        Value::Integer(i) => Some(*i),
        Value::Number(x) if x.is_finite() => Some(x.floor() as i64),
        Value::String(s) => {
            let n: Option<f64> = lua.coerce_number(Value::String(s.clone())).ok().flatten();
            n.filter(|x| x.is_finite()).map(|x| x.floor() as i64)
        }
        _ => None,
    }
}

/// `lua_tostring` of a key: strings as they are, numbers as Lua writes them.
fn lua_key_string(v: &Value) -> Option<String> {
    match v {
        Value::String(s) => Some(s.to_string_lossy()),
        Value::Integer(i) => Some(i.to_string()),
        Value::Number(x) => Some(if x.fract() == 0.0 && x.is_finite() {
            format!("{x:.1}")
        } else {
            format!("{x}")
        }),
        _ => None,
    }
}

impl UserData for JsonObj {
    fn add_methods<M: UserDataMethods<Self>>(m: &mut M) {
        m.add_meta_method(MetaMethod::Index, |lua, this, key: Value| match &this.0 {
            J::Obj(o) => match lua_key_string(&key) {
                Some(k) => push_json(lua, o.get(&k).unwrap_or(&J::Null)),
                None => Ok(Value::Nil),
            },
            J::Arr(a) => {
                let i = lua_to_integer(lua, &key).unwrap_or(0);
                let item = (i >= 1).then(|| a.get((i - 1) as usize)).flatten();
                push_json(lua, item.unwrap_or(&J::Null))
            }
            _ => Ok(Value::Nil),
        });
        m.add_meta_method(MetaMethod::NewIndex, |_, _, _: MultiValue| -> mlua::Result<()> {
            Err(mlua::Error::runtime(
                "fake: assigning into a decoded JSON value is not pinned by a transcript; convert it to a table first",
            ))
        });
        m.add_meta_method(MetaMethod::Len, |_, this, ()| {
            Ok(match &this.0 {
                J::Str(s) => Some(s.len() as i64),
                J::Arr(a) => Some(a.len() as i64),
                J::Obj(o) => Some(o.len() as i64),
                J::Null => None,
                J::Num(_) | J::Bool(_) => Some(1),
            })
        });
        m.add_meta_method(MetaMethod::Pairs, |lua, this, ()| {
            let items: Vec<(String, J)> = match &this.0 {
                J::Obj(o) => o.iter().map(|(k, v)| (k.clone(), v.clone())).collect(),
                // Aseprite's iterator over an array yields nothing (transcript 06).
                J::Arr(_) => Vec::new(),
                _ => return Ok(MultiValue::new()),
            };
            let pos = std::cell::Cell::new(0usize);
            let next = lua.create_function(move |lua, _: MultiValue| {
                let i = pos.get();
                match items.get(i) {
                    Some((k, v)) => {
                        pos.set(i + 1);
                        Ok(MultiValue::from_vec(vec![
                            Value::String(lua.create_string(k)?),
                            push_json(lua, v)?,
                        ]))
                    }
                    None => Ok(MultiValue::new()),
                }
            })?;
            Ok(MultiValue::from_vec(vec![
                Value::Function(next),
                Value::Nil,
                Value::Nil,
            ]))
        });
        m.add_meta_method(MetaMethod::ToString, |_, this, ()| Ok(this.0.to_text()));
        m.add_meta_function(
            MetaMethod::Eq,
            |_, (a, b): (AnyUserData, AnyUserData)| match (
                a.borrow::<JsonObj>(),
                b.borrow::<JsonObj>(),
            ) {
                (Ok(x), Ok(y)) => Ok(x.0 == y.0),
                _ => Ok(false),
            },
        );
    }
}

/// A decoded PNG: width, height, RGBA bytes, and for an 8-bit palette PNG
/// its indices and palette (RGBA per entry).
type DecodedPng = (u32, u32, Vec<u8>, Option<(Vec<u8>, Vec<u8>)>);

/// A PNG as the fake's Image{fromFile=} reads it.
fn png_read(path: &str) -> Result<DecodedPng, String> {
    let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    let mut dec = png::Decoder::new(std::io::Cursor::new(&bytes));
    dec.set_transformations(png::Transformations::IDENTITY);
    let mut indexed = None;
    if let Ok(mut reader) = dec.read_info() {
        let info = reader.info();
        if info.color_type == png::ColorType::Indexed && info.bit_depth == png::BitDepth::Eight {
            let rgb = info.palette.as_deref().unwrap_or(&[]).to_vec();
            let trns = info.trns.as_deref().unwrap_or(&[]).to_vec();
            let mut pal = Vec::new();
            for (i, c) in rgb.chunks(3).enumerate() {
                pal.extend_from_slice(c);
                pal.push(trns.get(i).copied().unwrap_or(255));
            }
            let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
            if let Ok(out) = reader.next_frame(&mut buf) {
                buf.truncate(out.buffer_size());
                indexed = Some((buf, pal));
            }
        }
    }
    let img = image::load_from_memory(&bytes).map_err(|e| e.to_string())?;
    let rgba = img.to_rgba8();
    let (w, h) = rgba.dimensions();
    Ok((w, h, rgba.into_raw(), indexed))
}

fn png_write_indexed(path: &str, w: u32, h: u32, idx: &[u8], pal: &[u8]) -> Result<(), String> {
    let file = std::fs::File::create(path).map_err(|e| e.to_string())?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(png::ColorType::Indexed);
    enc.set_depth(png::BitDepth::Eight);
    let rgb: Vec<u8> = pal.chunks(4).flat_map(|c| c[..3].to_vec()).collect();
    let trns: Vec<u8> = pal.chunks(4).map(|c| c[3]).collect();
    enc.set_palette(rgb);
    enc.set_trns(trns);
    let mut wr = enc.write_header().map_err(|e| e.to_string())?;
    wr.write_image_data(idx).map_err(|e| e.to_string())
}

pub fn install_native(lua: &Lua) -> mlua::Result<()> {
    let n = lua.create_table()?;
    n.set(
        "proxy",
        lua.create_function(|lua, (state, class): (Table, Table)| {
            lua.create_userdata(Proxy { state, class })
        })?,
    )?;
    // The state and the class of a proxy, or nil for anything else.
    n.set(
        "state",
        lua.create_function(|_, v: Value| match v {
            Value::UserData(ud) => Ok(Proxy::parts(&ud).ok().map(|(s, _)| s)),
            _ => Ok(None),
        })?,
    )?;
    n.set(
        "class",
        lua.create_function(|_, v: Value| match v {
            Value::UserData(ud) => Ok(Proxy::parts(&ud).ok().map(|(_, c)| c)),
            _ => Ok(None),
        })?,
    )?;
    n.set(
        "png_read",
        lua.create_function(|lua, path: String| match png_read(&path) {
            Ok((w, h, rgba, indexed)) => {
                let (idx, pal) = match indexed {
                    Some((i, p)) => (
                        Value::String(lua.create_string(&i)?),
                        Value::String(lua.create_string(&p)?),
                    ),
                    None => (Value::Nil, Value::Nil),
                };
                Ok(MultiValue::from_vec(vec![
                    Value::Integer(w as i64),
                    Value::Integer(h as i64),
                    Value::String(lua.create_string(&rgba)?),
                    idx,
                    pal,
                ]))
            }
            Err(e) => Ok(MultiValue::from_vec(vec![
                Value::Nil,
                Value::String(lua.create_string(e)?),
            ])),
        })?,
    )?;
    n.set(
        "png_write",
        lua.create_function(
            |_, (path, w, h, bytes): (String, u32, u32, mlua::LuaString)| {
                image::save_buffer(&path, &bytes.as_bytes(), w, h, image::ColorType::Rgba8)
                    .map_err(|e| mlua::Error::runtime(format!("png_write {path}: {e}")))
            },
        )?,
    )?;
    // An 8-bit palette PNG: one index per pixel, the palette as RGBA per entry.
    n.set(
        "png_write_indexed",
        lua.create_function(
            |_, (path, w, h, idx, pal): (String, u32, u32, mlua::LuaString, mlua::LuaString)| {
                png_write_indexed(&path, w, h, &idx.as_bytes(), &pal.as_bytes())
                    .map_err(|e| mlua::Error::runtime(format!("png_write_indexed {path}: {e}")))
            },
        )?,
    )?;
    n.set(
        "gif_write",
        lua.create_function(
            |_, (path, w, h, frames, delays): (String, u32, u32, Vec<mlua::LuaString>, Vec<u32>)| {
                let write = || -> Result<(), String> {
                    let file = std::fs::File::create(&path).map_err(|e| e.to_string())?;
                    let mut enc = image::codecs::gif::GifEncoder::new(std::io::BufWriter::new(file));
                    for (f, d) in frames.iter().zip(delays.iter().chain(std::iter::repeat(&100))) {
                        let buf = image::RgbaImage::from_raw(w, h, f.as_bytes().to_vec())
                            .ok_or("frame size")?;
                        let delay = image::Delay::from_numer_denom_ms(*d, 1);
                        enc.encode_frame(image::Frame::from_parts(buf, 0, 0, delay))
                            .map_err(|e| e.to_string())?;
                    }
                    Ok(())
                };
                write().map_err(|e| mlua::Error::runtime(format!("gif_write {path}: {e}")))
            },
        )?,
    )?;
    n.set(
        "json_decode",
        lua.create_function(|lua, s: mlua::LuaString| {
            let v: serde_json::Value = serde_json::from_slice(&s.as_bytes())
                .map_err(|e| mlua::Error::runtime(format!("{e}")))?;
            lua.create_userdata(JsonObj(J::from_serde(&v)))
        })?,
    )?;
    // The JSON text of a decoded value, or nil for anything else.
    n.set(
        "json_dump",
        lua.create_function(|_, v: Value| match v {
            Value::UserData(ud) => Ok(ud.borrow::<JsonObj>().ok().map(|j| j.0.to_text())),
            _ => Ok(None),
        })?,
    )?;
    n.set("fmt_g17", lua.create_function(|_, x: f64| Ok(fmt_g17(x)))?)?;
    n.set(
        "exists",
        lua.create_function(|_, p: String| Ok(Path::new(&p).exists()))?,
    )?;
    n.set(
        "abs_path",
        lua.create_function(|_, p: String| {
            Ok(std::path::absolute(&p)
                .map(|a| a.to_string_lossy().into_owned())
                .unwrap_or(p))
        })?,
    )?;
    n.set(
        "remove_dir",
        lua.create_function(|_, p: String| Ok(std::fs::remove_dir(&p).is_ok()))?,
    )?;
    n.set(
        "is_file",
        lua.create_function(|_, p: String| Ok(Path::new(&p).is_file()))?,
    )?;
    n.set(
        "is_dir",
        lua.create_function(|_, p: String| Ok(Path::new(&p).is_dir()))?,
    )?;
    n.set(
        "list_dir",
        lua.create_function(|_, p: String| {
            let mut names: Vec<String> = std::fs::read_dir(&p)
                .map(|rd| {
                    rd.filter_map(|e| e.ok())
                        .map(|e| e.file_name().to_string_lossy().into_owned())
                        .collect()
                })
                .unwrap_or_default();
            names.sort();
            Ok(names)
        })?,
    )?;
    n.set(
        "mkdirs",
        lua.create_function(|_, p: String| Ok(std::fs::create_dir_all(&p).is_ok()))?,
    )?;
    // debug.getinfo(level, "S"): Aseprite opens Lua's debug library, mlua's
    // safe mode does not; the stack's source names are all batch.lua needs.
    n.set(
        "getinfo",
        lua.create_function(|lua, (level, _what): (usize, Option<String>)| {
            let info = lua.inspect_stack(level, |d| {
                let s = d.source();
                (
                    s.source.map(|c| c.into_owned()),
                    s.short_src.map(|c| c.into_owned()),
                    s.what,
                )
            });
            match info {
                Some((source, short_src, what)) => {
                    let t = lua.create_table()?;
                    t.set("source", source)?;
                    t.set("short_src", short_src)?;
                    t.set("what", what)?;
                    Ok(Value::Table(t))
                }
                None => Ok(Value::Nil),
            }
        })?,
    )?;
    lua.globals().set("__native", n)?;
    Ok(())
}

/// A Lua state with the fake Aseprite loaded (`app`, `Sprite`, ..., `fake`).
pub fn fake_lua() -> Lua {
    let lua = Lua::new();
    install_native(&lua).unwrap();
    let fake = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/lua_fake/app.lua");
    lua.load(std::fs::read_to_string(&fake).unwrap())
        .set_name("@tests/lua_fake/app.lua")
        .exec()
        .unwrap();
    lua
}

/// A fresh empty folder under the system temp dir (one per call).
pub fn temp_dir(tag: &str) -> PathBuf {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let p = std::env::temp_dir().join(format!(
        "pixtween-lua-{}-{}-{}",
        tag,
        std::process::id(),
        N.fetch_add(1, std::sync::atomic::Ordering::SeqCst)
    ));
    let _ = std::fs::remove_dir_all(&p);
    std::fs::create_dir_all(&p).unwrap();
    p
}

/// Runs Lua code; a Lua error fails the test with the code and the error.
pub fn exec(lua: &Lua, code: &str) {
    if let Err(e) = lua.load(code).exec() {
        panic!("Lua error in {code}: {e}");
    }
}

/// Evaluates Lua code; a Lua error fails the test with the code and the error.
pub fn eval<T: mlua::FromLua>(lua: &Lua, code: &str) -> T {
    match lua.load(code).eval::<T>() {
        Ok(v) => v,
        Err(e) => panic!("Lua error in {code}: {e}"),
    }
}

/// Plain Lua 5.4 (no fake) with `require "pixtween.x"` finding lua/pixtween/x.lua:
/// the pure modules under test.
pub fn pure_lua() -> Lua {
    let lua = Lua::new();
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("lua");
    let path = format!("{}/?.lua", dir.display());
    exec(
        &lua,
        &format!("package.path = {path:?} .. ';' .. package.path"),
    );
    lua
}
