//! Native helpers the fake Aseprite (`tests/lua_fake/app.lua`) needs from
//! Rust: PNG read/write, JSON with Aseprite's number rules (every decoded
//! number is a float), folders. Shared by the Lua test files with
//! `#[path = "lua_fake/native.rs"] mod native;`.

#![allow(dead_code)]

use mlua::{Lua, Value};
use std::path::{Path, PathBuf};

fn json_to_lua(lua: &Lua, v: &serde_json::Value) -> mlua::Result<Value> {
    Ok(match v {
        serde_json::Value::Null => Value::Nil,
        serde_json::Value::Bool(b) => Value::Boolean(*b),
        // Aseprite's json.decode gives every number as a float.
        serde_json::Value::Number(n) => Value::Number(n.as_f64().unwrap_or(f64::NAN)),
        serde_json::Value::String(s) => Value::String(lua.create_string(s)?),
        serde_json::Value::Array(a) => {
            let t = lua.create_table()?;
            for (i, x) in a.iter().enumerate() {
                t.raw_set(i + 1, json_to_lua(lua, x)?)?;
            }
            Value::Table(t)
        }
        serde_json::Value::Object(o) => {
            let t = lua.create_table()?;
            for (k, x) in o {
                t.raw_set(k.as_str(), json_to_lua(lua, x)?)?;
            }
            Value::Table(t)
        }
    })
}

fn lua_to_json(v: &Value) -> mlua::Result<serde_json::Value> {
    Ok(match v {
        Value::Nil => serde_json::Value::Null,
        Value::Boolean(b) => serde_json::Value::Bool(*b),
        Value::Integer(i) => serde_json::Value::from(*i),
        // A float stays a float ("3.0"): a job field that must be an integer fails loudly.
        Value::Number(n) => serde_json::Number::from_f64(*n)
            .map(serde_json::Value::Number)
            .ok_or_else(|| mlua::Error::runtime("json.encode: NaN or infinity"))?,
        Value::String(s) => serde_json::Value::String(s.to_str()?.to_string()),
        Value::Table(t) => {
            let len = t.raw_len();
            let count = t.pairs::<Value, Value>().count();
            if len > 0 && count == len {
                let mut a = Vec::with_capacity(len);
                for i in 1..=len {
                    a.push(lua_to_json(&t.raw_get::<Value>(i)?)?);
                }
                serde_json::Value::Array(a)
            } else {
                let mut o = serde_json::Map::new();
                for pair in t.pairs::<Value, Value>() {
                    let (k, x) = pair?;
                    let key = match k {
                        Value::String(s) => s.to_str()?.to_string(),
                        Value::Integer(i) => i.to_string(),
                        other => {
                            return Err(mlua::Error::runtime(format!(
                                "json.encode: key of type {}",
                                other.type_name()
                            )));
                        }
                    };
                    o.insert(key, lua_to_json(&x)?);
                }
                serde_json::Value::Object(o)
            }
        }
        other => {
            return Err(mlua::Error::runtime(format!(
                "json.encode: value of type {}",
                other.type_name()
            )));
        }
    })
}

pub fn install_native(lua: &Lua) -> mlua::Result<()> {
    let n = lua.create_table()?;
    n.set(
        "png_read",
        lua.create_function(|lua, path: String| match image::open(&path) {
            Ok(img) => {
                let rgba = img.to_rgba8();
                let (w, h) = rgba.dimensions();
                Ok((
                    Value::Integer(w as i64),
                    Value::Integer(h as i64),
                    Value::String(lua.create_string(rgba.as_raw())?),
                ))
            }
            Err(e) => Ok((
                Value::Nil,
                Value::String(lua.create_string(e.to_string())?),
                Value::Nil,
            )),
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
    n.set(
        "json_decode",
        lua.create_function(|lua, s: String| {
            let v: serde_json::Value = serde_json::from_str(&s)
                .map_err(|e| mlua::Error::runtime(format!("json.decode: {e}")))?;
            json_to_lua(lua, &v)
        })?,
    )?;
    n.set(
        "json_encode",
        lua.create_function(|_, v: Value| {
            let j = lua_to_json(&v)?;
            Ok(j.to_string())
        })?,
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
    n.set(
        "rmdir",
        lua.create_function(|_, p: String| {
            Ok(std::fs::remove_dir(&p).is_ok() || !Path::new(&p).exists())
        })?,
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
