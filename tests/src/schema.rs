//! A small JSON Schema checker for the project's own schemas (`assets/schemas/`): the keywords
//! they use (`type`, `enum`, `const`, `required`, `properties`, `additionalProperties: false`,
//! `items`, `prefixItems`, `minItems`, `maxItems`, `minimum`, `maximum`, local `$ref`). Written
//! here rather than taken from a crate: the `jsonschema` crate would bring a regex engine and an
//! HTTP client into the test build for these few keywords. It exists to catch a record field the
//! schema does not document, or one documented wrongly.

use serde_json::Value;

/// Every violation of `schema` by `value`, each with its JSON path.
pub fn violations(schema: &Value, value: &Value) -> Vec<String> {
    let mut out = Vec::new();
    check(schema, schema, value, "$", &mut out);
    out
}

fn type_ok(t: &str, v: &Value) -> bool {
    match t {
        "null" => v.is_null(),
        "boolean" => v.is_boolean(),
        "integer" => v.is_i64() || v.is_u64(),
        "number" => v.is_number(),
        "string" => v.is_string(),
        "array" => v.is_array(),
        "object" => v.is_object(),
        _ => false,
    }
}

fn check(root: &Value, s: &Value, v: &Value, path: &str, out: &mut Vec<String>) {
    if let Some(r) = s.get("$ref").and_then(Value::as_str) {
        let Some(target) = r
            .strip_prefix("#/")
            .map(|p| p.split('/').fold(root, |node, key| &node[key]))
        else {
            out.push(format!("{path}: unsupported $ref {r}"));
            return;
        };
        check(root, target, v, path, out);
    }
    if let Some(t) = s.get("type") {
        let ok = match t {
            Value::String(t) => type_ok(t, v),
            Value::Array(ts) => ts.iter().filter_map(Value::as_str).any(|t| type_ok(t, v)),
            _ => true,
        };
        if !ok {
            out.push(format!("{path}: {v} is not of type {t}"));
            return;
        }
    }
    if let Some(e) = s.get("enum").and_then(Value::as_array)
        && !e.contains(v)
    {
        out.push(format!(
            "{path}: {v} is not one of {}",
            Value::Array(e.clone())
        ));
    }
    if let Some(c) = s.get("const")
        && c != v
    {
        out.push(format!("{path}: {v} is not {c}"));
    }
    if let Some(x) = v.as_f64() {
        if let Some(m) = s.get("minimum").and_then(Value::as_f64)
            && x < m
        {
            out.push(format!("{path}: {x} < minimum {m}"));
        }
        if let Some(m) = s.get("maximum").and_then(Value::as_f64)
            && x > m
        {
            out.push(format!("{path}: {x} > maximum {m}"));
        }
    }
    if let Some(obj) = v.as_object() {
        let props = s.get("properties").and_then(Value::as_object);
        for r in s
            .get("required")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            if let Some(k) = r.as_str()
                && !obj.contains_key(k)
            {
                out.push(format!("{path}: required `{k}` is missing"));
            }
        }
        for (k, x) in obj {
            match props.and_then(|p| p.get(k)) {
                Some(ps) => check(root, ps, x, &format!("{path}.{k}"), out),
                None if s.get("additionalProperties") == Some(&Value::Bool(false)) => {
                    out.push(format!("{path}: `{k}` is not in the schema"));
                }
                None => {}
            }
        }
    }
    if let Some(items) = v.as_array() {
        let n = items.len() as u64;
        if let Some(m) = s.get("minItems").and_then(Value::as_u64)
            && n < m
        {
            out.push(format!("{path}: {n} items, at least {m}"));
        }
        if let Some(m) = s.get("maxItems").and_then(Value::as_u64)
            && n > m
        {
            out.push(format!("{path}: {n} items, at most {m}"));
        }
        let prefix = s.get("prefixItems").and_then(Value::as_array);
        for (i, x) in items.iter().enumerate() {
            let p = format!("{path}[{i}]");
            match prefix.and_then(|pre| pre.get(i)) {
                Some(ps) => check(root, ps, x, &p, out),
                None => {
                    if let Some(is) = s.get("items") {
                        check(root, is, x, &p, out);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn the_checker_finds_what_is_wrong_and_passes_what_is_right() {
        let schema = json!({
            "type": "object", "required": ["a"], "additionalProperties": false,
            "properties": {
                "a": {"$ref": "#/$defs/pos"},
                "b": {"type": ["string", "null"], "enum": ["x", null]},
                "c": {"type": "array", "items": {"type": "integer"}, "maxItems": 2}
            },
            "$defs": {"pos": {"type": "number", "minimum": 0}}
        });
        assert!(violations(&schema, &json!({"a": 1.5, "b": null, "c": [1, 2]})).is_empty());
        let v = violations(
            &schema,
            &json!({"a": -1, "b": "y", "c": [1, 2.5, 3], "d": 0}),
        );
        assert_eq!(v.len(), 5, "{v:?}");
        assert!(v.iter().any(|e| e == "$: `d` is not in the schema"));
        assert!(v.iter().any(|e| e.starts_with("$.a: -1")));
        assert!(v.iter().any(|e| e.starts_with("$.c[1]")));
        assert_eq!(
            violations(&schema, &json!({})),
            ["$: required `a` is missing"]
        );
    }
}
