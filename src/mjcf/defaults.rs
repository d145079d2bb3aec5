//! MJCF default classes, for reading an attribute an element inherits (a geom's `type` or
//! `size` from its class): own `class`, else the nearest enclosing `childclass`, else `main`;
//! each class falls back to its parent class.

use std::collections::HashMap;

use opensim_convert::xml::Element;

/// Attributes per element tag, as one class sets them.
type TagAttrs = HashMap<String, Vec<(String, String)>>;

/// The `<default>` tree, flattened.
#[derive(Debug, Default)]
pub struct Defaults {
    /// class -> (parent class, tag -> attributes)
    classes: HashMap<String, (Option<String>, TagAttrs)>,
}

impl Defaults {
    /// Reads every top-level `<default>` of `root`.
    pub fn of(root: &Element) -> Defaults {
        let mut d = Defaults::default();
        for top in root.children.iter().filter(|c| c.name == "default") {
            d.add(top, None);
        }
        d
    }

    fn add(&mut self, el: &Element, parent: Option<&str>) {
        let class = el.attr("class").unwrap_or("main").to_owned();
        let entry = self
            .classes
            .entry(class.clone())
            .or_insert_with(|| (parent.map(str::to_owned), HashMap::new()));
        for c in el.children.iter().filter(|c| c.name != "default") {
            let attrs = entry.1.entry(c.name.clone()).or_default();
            for (k, v) in &c.attrs {
                match attrs.iter_mut().find(|(a, _)| a == k) {
                    Some((_, old)) => *old = v.clone(),
                    None => attrs.push((k.clone(), v.clone())),
                }
            }
        }
        for c in el.children.iter().filter(|c| c.name == "default") {
            self.add(c, Some(&class));
        }
    }

    /// Attribute `key` of `el` (a `tag` element), own or inherited from class `class`.
    pub fn attr<'a>(&'a self, el: &'a Element, class: &str, key: &str) -> Option<&'a str> {
        if let Some(v) = el.attr(key) {
            return Some(v);
        }
        let mut c = Some(el.attr("class").unwrap_or(class).to_owned());
        while let Some(name) = c {
            let (parent, tags) = self.classes.get(&name)?;
            if let Some(v) = tags
                .get(&el.name)
                .and_then(|a| a.iter().find(|(k, _)| k == key))
            {
                return Some(&v.1);
            }
            c = parent.clone();
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use opensim_convert::xml::parse;
    use std::path::Path;

    #[test]
    fn inherits_through_parent_classes() {
        let root = parse(
            r#"<mujoco><default><geom size="1"/><default class="a"><geom type="box"/>
               <default class="b"><geom rgba="1 0 0 1"/></default></default></default></mujoco>"#,
            Path::new("test"),
        )
        .unwrap();
        let d = Defaults::of(&root);
        let g = parse(r#"<geom class="b"/>"#, Path::new("g")).unwrap();
        assert_eq!(d.attr(&g, "main", "type"), Some("box"));
        assert_eq!(d.attr(&g, "main", "size"), Some("1"));
        let plain = parse(r#"<geom/>"#, Path::new("g")).unwrap();
        assert_eq!(d.attr(&plain, "main", "type"), None);
        assert_eq!(d.attr(&plain, "a", "type"), Some("box"));
    }
}
