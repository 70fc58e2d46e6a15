//! Reads a hand-written FMI 2.0 `modelDescription.xml` at build time and writes the typed Rust
//! interface of its model, so every fact of the interface is written once, in the XML:
//!
//! - the identifier, GUID, log categories and default experiment as constants;
//! - `vr::NAME`, the value reference of each variable, and `start::NAME`, its start value;
//! - `VARIABLES`, the table the FMI layer checks every call against, and its index `VR_INDEX`;
//! - `Parameters` and `Inputs`: one typed field per parameter / input, with `Default` from the
//!   start values and `fmi2_slave::Store` (get and set by value reference) implemented;
//! - `Output`: one variant per output and calculated parameter, for an exhaustive `match`;
//! - one Rust enum per `Enumeration` type, or a mapping onto an enum the model already has;
//! - Integer twins of Enumerations ([`Generator::integer_twin`]): an Integer variable of its own
//!   value reference that reads and writes the Enumeration's field, for masters that cannot set
//!   an Enumeration (no state of its own, so the two always agree);
//! - the interfaces offered (`MODEL_EXCHANGE`, `PROVIDES_DIRECTIONAL_DERIVATIVE`) and the
//!   continuous states with their derivatives (`STATES`, `DERIVATIVES`, from the `derivative`
//!   attributes), for the layer's Model Exchange.
//!
//! A name that is not a Rust identifier (`der(x)`) is written with `_` for each character
//! that cannot be in one, trailing ones dropped (`vr::der_x`).
//!
//! Renaming, retyping or removing a variable in the XML changes these items, so the model that
//! uses them no longer compiles: nothing is looked up by name at run time.

use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

#[derive(Debug, Deserialize)]
struct ModelDescription {
    #[serde(rename = "@guid")]
    guid: String,
    #[serde(rename = "CoSimulation")]
    co_simulation: CoSimulation,
    #[serde(rename = "ModelExchange", default)]
    model_exchange: Option<CoSimulation>,
    #[serde(rename = "TypeDefinitions", default)]
    type_definitions: Option<TypeDefinitions>,
    #[serde(rename = "LogCategories", default)]
    log_categories: Option<LogCategories>,
    #[serde(rename = "DefaultExperiment")]
    default_experiment: DefaultExperiment,
    #[serde(rename = "ModelVariables")]
    model_variables: ModelVariables,
}

#[derive(Debug, Deserialize)]
struct CoSimulation {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: String,
    #[serde(rename = "@providesDirectionalDerivative", default)]
    provides_directional_derivative: Option<String>,
    #[serde(rename = "@canInterpolateInputs", default)]
    can_interpolate_inputs: Option<String>,
    #[serde(rename = "@maxOutputDerivativeOrder", default)]
    max_output_derivative_order: Option<String>,
}

impl CoSimulation {
    fn can_interpolate_inputs(&self) -> bool {
        self.can_interpolate_inputs.as_deref() == Some("true")
    }

    /// The declared order, 0 when absent; an attribute that is no count stops the build.
    fn max_output_derivative_order(&self) -> Result<u32, String> {
        match self.max_output_derivative_order.as_deref() {
            None => Ok(0),
            Some(text) => text.trim().parse().map_err(|_| {
                format!("maxOutputDerivativeOrder=\"{text}\" is not an unsigned integer")
            }),
        }
    }

    fn provides_directional_derivative(&self) -> bool {
        self.provides_directional_derivative.as_deref() == Some("true")
    }
}

#[derive(Debug, Deserialize)]
struct TypeDefinitions {
    #[serde(rename = "SimpleType", default)]
    simple_types: Vec<SimpleType>,
}

#[derive(Debug, Deserialize)]
struct SimpleType {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@description", default)]
    description: String,
    #[serde(rename = "Enumeration", default)]
    enumeration: Option<EnumerationType>,
}

#[derive(Debug, Deserialize)]
struct EnumerationType {
    #[serde(rename = "Item", default)]
    items: Vec<Item>,
}

#[derive(Debug, Deserialize)]
struct Item {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@value")]
    value: i32,
    #[serde(rename = "@description", default)]
    description: String,
}

#[derive(Debug, Deserialize)]
struct LogCategories {
    #[serde(rename = "Category", default)]
    categories: Vec<Category>,
}

#[derive(Debug, Deserialize)]
struct Category {
    #[serde(rename = "@name")]
    name: String,
}

#[derive(Debug, Deserialize)]
struct DefaultExperiment {
    #[serde(rename = "@tolerance")]
    tolerance: f64,
    #[serde(rename = "@stepSize")]
    step_size: f64,
}

#[derive(Debug, Deserialize)]
struct ModelVariables {
    #[serde(rename = "ScalarVariable", default)]
    variables: Vec<ScalarVariable>,
}

#[derive(Debug, Deserialize)]
struct ScalarVariable {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@valueReference")]
    value_reference: u32,
    #[serde(rename = "@description", default)]
    description: String,
    #[serde(rename = "@causality", default = "local")]
    causality: String,
    #[serde(rename = "@variability", default = "continuous")]
    variability: String,
    #[serde(rename = "@initial", default)]
    initial: Option<String>,
    #[serde(rename = "Real", default)]
    real: Option<TypeAttributes>,
    #[serde(rename = "Integer", default)]
    integer: Option<TypeAttributes>,
    #[serde(rename = "Enumeration", default)]
    enumeration: Option<TypeAttributes>,
    #[serde(rename = "Boolean", default)]
    boolean: Option<TypeAttributes>,
    #[serde(rename = "String", default)]
    string: Option<TypeAttributes>,
}

#[derive(Debug, Deserialize)]
struct TypeAttributes {
    #[serde(rename = "@start", default)]
    start: Option<String>,
    #[serde(rename = "@declaredType", default)]
    declared_type: Option<String>,
    #[serde(rename = "@unit", default)]
    unit: Option<String>,
    #[serde(rename = "@min", default)]
    min: Option<String>,
    #[serde(rename = "@max", default)]
    max: Option<String>,
    /// Index (1-based, in `ModelVariables`) of the state this variable is the derivative of.
    #[serde(rename = "@derivative", default)]
    derivative: Option<usize>,
}

fn local() -> String {
    "local".into()
}
fn continuous() -> String {
    "continuous".into()
}

/// The GUID a model description must carry: the fingerprint of its content, so that any change
/// of the file gives the FMU a new GUID (FMI 2.0 section 2.2.1: the guid lets a master check that
/// the XML and the binary belong together, and tools key cached descriptions on it). It is the
/// 128-bit FNV-1a hash of the file's text with CRLF read as LF and the `guid` attribute's value
/// left empty (`guid=""`), written as `{8-4-4-4-12}` hex digits.
pub fn fingerprint(xml: &str) -> String {
    let text = xml.replace("\r\n", "\n");
    let blanked = match guid_span(&text) {
        Some((start, end)) => format!("{}{}", &text[..start], &text[end..]),
        None => text,
    };
    const OFFSET: u128 = 0x6c62272e07bb014262b821756295c58d;
    const PRIME: u128 = 0x0000000001000000000000000000013b;
    let h = blanked
        .bytes()
        .fold(OFFSET, |h, b| (h ^ u128::from(b)).wrapping_mul(PRIME));
    let hex = format!("{h:032x}");
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &hex[..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..]
    )
}

/// Where the value of the first `guid="…"` attribute lies in `text` (start, end), if it has one.
fn guid_span(text: &str) -> Option<(usize, usize)> {
    let start = text.find("guid=\"")? + "guid=\"".len();
    let end = text[start..].find('"').map_or(text.len(), |n| start + n);
    Some((start, end))
}

/// An error naming the file and the GUID to write unless the model description's `guid` is
/// its [`fingerprint`].
pub fn check_guid(xml: &str, origin: &str) -> Result<(), String> {
    let have = guid_span(xml).map_or("", |(start, end)| &xml[start..end]);
    let want = fingerprint(xml);
    if have == want {
        return Ok(());
    }
    Err(format!(
        "{origin}: guid \"{have}\" is not the fingerprint of the file's content (it changed): set guid=\"{want}\""
    ))
}

/// The Rust identifier of a variable name: each character that cannot be in one becomes `_`,
/// trailing `_` are dropped (`der(x)` → `der_x`).
fn ident(name: &str) -> String {
    let mapped: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let trimmed = mapped.trim_end_matches('_');
    match trimmed.chars().next() {
        Some(c) if !c.is_ascii_digit() => trimmed.to_string(),
        _ => format!("v_{trimmed}"),
    }
}

/// `snake_case` or `lowerCamel` → `UpperCamel`.
fn camel(word: &str) -> String {
    word.split('_')
        .map(|part| {
            let mut chars = part.chars();
            match chars.next() {
                Some(first) => first.to_uppercase().chain(chars).collect(),
                None => String::new(),
            }
        })
        .collect()
}

/// Parameters that live in a struct the model already has (shared by several models, say)
/// instead of as fields of `Parameters` itself.
#[derive(Debug, Clone)]
pub struct Group {
    /// The field of `Parameters` that holds the struct.
    pub field: &'static str,
    /// Path of the struct's type; it must have exactly the `members`' fields, all public.
    pub rust_type: &'static str,
    /// (variable name in the XML, field name in the struct).
    pub members: &'static [(&'static str, &'static str)],
}

/// What the generator is told beyond the XML: groups of parameters and the Rust enums that
/// stand for `Enumeration` types.
#[derive(Debug, Clone, Default)]
pub struct Generator {
    groups: Vec<Group>,
    /// `SimpleType` name → path of an existing Rust enum whose variants are the items' names
    /// in UpperCamel case (`rational_fit` → `RationalFit`).
    enumerations: BTreeMap<String, String>,
    /// Integer twin's name → the name of the Enumeration whose field it reads and writes.
    twins: BTreeMap<String, String>,
}

/// The base type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Base {
    Real,
    Integer,
    Enumeration,
    Boolean,
    String,
}

impl Base {
    fn name(self) -> &'static str {
        match self {
            Base::Real => "Real",
            Base::Integer => "Integer",
            Base::Enumeration => "Enumeration",
            Base::Boolean => "Boolean",
            Base::String => "String",
        }
    }
}

/// A variable as the generator needs it.
struct Var<'a> {
    sv: &'a ScalarVariable,
    base: Base,
    attrs: &'a TypeAttributes,
    /// The Rust path of the field that stores it (`mechanism.e`, `Kp`).
    field: String,
    /// Its name as a Rust identifier (see [`ident`]).
    id: String,
    /// For an Integer twin: the `SimpleType` of the Enumeration whose field (`field`) it shares.
    twin_of: Option<String>,
}

impl Generator {
    pub fn new() -> Self {
        Self::default()
    }

    /// Stores the `members` in a field `field` of type `rust_type`.
    pub fn group(mut self, group: Group) -> Self {
        self.groups.push(group);
        self
    }

    /// Uses the existing Rust enum `rust_type` for the `Enumeration` type `declared_type`.
    pub fn enumeration(mut self, declared_type: &str, rust_type: &str) -> Self {
        self.enumerations
            .insert(declared_type.to_string(), rust_type.to_string());
        self
    }

    /// Makes the Integer variable `twin` a second name, with its own value reference, of the
    /// Enumeration `enumeration`: it has no field of its own, `fmi2GetInteger` reads the
    /// Enumeration's item value and `fmi2SetInteger` sets the Enumeration, refusing a value that
    /// is no item with a message naming `twin`. The model description must declare `twin` as an
    /// Integer of the same causality and variability, with the Enumeration's start value and
    /// `min`/`max` the smallest and largest item values (the build stops otherwise).
    /// [Some masters (Ecos 0.7) cannot set Enumerations at all; FMI 2.0 forbids making the
    /// twin an alias (the same value reference), since at most one variable of an alias set may
    /// be settable or have a start value.]
    pub fn integer_twin(mut self, twin: &str, enumeration: &str) -> Self {
        self.twins.insert(twin.to_string(), enumeration.to_string());
        self
    }

    /// For a build script: reads `xml_path` (relative to the crate), writes
    /// `$OUT_DIR/interface.rs`, and tells cargo to rerun when the XML changes. A malformed
    /// description stops the build with a message naming the file and the variable.
    pub fn build(&self, xml_path: &str) {
        println!("cargo:rerun-if-changed={xml_path}");
        let xml = std::fs::read_to_string(xml_path)
            .unwrap_or_else(|e| panic!("cannot read {xml_path}: {e}"));
        check_guid(&xml, xml_path).unwrap_or_else(|e| panic!("{e}"));
        let code = self
            .generate(&xml, xml_path)
            .unwrap_or_else(|e| panic!("{e}"));
        let out = std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR");
        std::fs::write(Path::new(&out).join("interface.rs"), code)
            .expect("write the generated interface");
    }

    /// Parses the model description `xml` and returns the Rust source of its interface.
    pub fn generate(&self, xml: &str, origin: &str) -> Result<String, String> {
        let md: ModelDescription =
            serde_xml_rs::from_str(xml).map_err(|e| format!("{origin}: cannot parse: {e}"))?;
        let types: BTreeMap<&str, &SimpleType> = md
            .type_definitions
            .iter()
            .flat_map(|t| &t.simple_types)
            .map(|t| (t.name.as_str(), t))
            .collect();
        let mut group_of: BTreeMap<&str, (&Group, &str)> = BTreeMap::new();
        for g in &self.groups {
            for (xml_name, field) in g.members {
                group_of.insert(xml_name, (g, field));
            }
        }
        let mut vars = Vec::new();
        let mut seen = BTreeMap::new();
        let mut idents = BTreeMap::new();
        for sv in &md.model_variables.variables {
            if let Some(other) = seen.insert(sv.value_reference, sv.name.as_str()) {
                return Err(format!(
                    "{origin}: valueReference {} is used by both '{other}' and '{}'",
                    sv.value_reference, sv.name
                ));
            }
            let (base, attrs) = match (
                &sv.real,
                &sv.integer,
                &sv.enumeration,
                &sv.boolean,
                &sv.string,
            ) {
                (Some(a), None, None, None, None) => (Base::Real, a),
                (None, Some(a), None, None, None) => (Base::Integer, a),
                (None, None, Some(a), None, None) => (Base::Enumeration, a),
                (None, None, None, Some(a), None) => (Base::Boolean, a),
                (None, None, None, None, Some(a)) => (Base::String, a),
                _ => {
                    return Err(format!(
                        "{origin}: '{}' needs exactly one type element",
                        sv.name
                    ));
                }
            };
            let field = match group_of.remove(sv.name.as_str()) {
                Some((g, f)) if sv.causality == "parameter" => format!("{}.{f}", g.field),
                Some(_) => {
                    return Err(format!(
                        "{origin}: '{}' is in a parameter group but is a {}",
                        sv.name, sv.causality
                    ));
                }
                None => ident(&sv.name),
            };
            let id = ident(&sv.name);
            if let Some(other) = idents.insert(id.clone(), sv.name.as_str()) {
                return Err(format!(
                    "{origin}: '{other}' and '{}' both become the Rust name '{id}'",
                    sv.name
                ));
            }
            vars.push(Var {
                sv,
                base,
                attrs,
                field,
                id,
                twin_of: None,
            });
        }
        self.resolve_twins(&mut vars, &types, origin)?;
        if let Some((name, (g, _))) = group_of.into_iter().next() {
            return Err(format!(
                "{origin}: the group '{}' ({}) expects a parameter '{name}', which the model description does not declare",
                g.field, g.rust_type
            ));
        }

        let mut out = String::new();
        self.write_header(&mut out, &md, origin);
        write_value_references(&mut out, &vars);
        write_starts(&mut out, &vars, origin)?;
        write_table(&mut out, &vars, &seen);
        let enums = self.write_enumerations(&mut out, &vars, &types, origin)?;
        self.write_store(
            &mut out,
            "Parameters",
            "The parameters, as set.",
            &vars,
            &enums,
            |v| v.sv.causality == "parameter",
        )?;
        self.write_store(
            &mut out,
            "Inputs",
            "The inputs, as set.",
            &vars,
            &enums,
            |v| v.sv.causality == "input",
        )?;
        write_outputs(&mut out, &vars);
        write_states(&mut out, &md, &vars, origin)?;
        Ok(out)
    }

    /// Points each Integer twin at its Enumeration's field, after checking that the model
    /// description declares the pair as [`Generator::integer_twin`] requires.
    fn resolve_twins(
        &self,
        vars: &mut [Var],
        types: &BTreeMap<&str, &SimpleType>,
        origin: &str,
    ) -> Result<(), String> {
        for (twin, enumeration) in &self.twins {
            let find = |name: &str| vars.iter().position(|v| v.sv.name == name);
            let (Some(t), Some(e)) = (find(twin), find(enumeration)) else {
                return Err(format!(
                    "{origin}: the Integer twin '{twin}' of '{enumeration}' needs both variables in the model description"
                ));
            };
            let (tv, ev) = (&vars[t], &vars[e]);
            let bad = |why: String| {
                Err(format!(
                    "{origin}: Integer twin '{twin}' of '{enumeration}': {why}"
                ))
            };
            if tv.base != Base::Integer || ev.base != Base::Enumeration {
                return bad(format!(
                    "'{twin}' must be an Integer and '{enumeration}' an Enumeration, not {} and {}",
                    tv.base.name(),
                    ev.base.name()
                ));
            }
            if (tv.sv.causality.as_str(), tv.sv.variability.as_str())
                != (ev.sv.causality.as_str(), ev.sv.variability.as_str())
            {
                return bad("causality and variability must be the Enumeration's".into());
            }
            let declared = ev.attrs.declared_type.clone().unwrap_or_default();
            let items = types
                .get(declared.as_str())
                .and_then(|t| t.enumeration.as_ref())
                .map(|e| e.items.as_slice())
                .unwrap_or_default();
            let lo = items.iter().map(|i| i.value).min();
            let hi = items.iter().map(|i| i.value).max();
            let int = |s: &Option<String>| s.as_deref().and_then(|s| s.parse::<i32>().ok());
            if int(&tv.attrs.min) != lo || int(&tv.attrs.max) != hi {
                return bad(format!(
                    "min and max must be the smallest and largest items of {declared}, {lo:?} and {hi:?}"
                ));
            }
            if int(&tv.attrs.start) != int(&ev.attrs.start) || int(&tv.attrs.start).is_none() {
                return bad("its start value must be the Enumeration's".into());
            }
            let field = ev.field.clone();
            vars[t].field = field;
            vars[t].twin_of = Some(declared);
        }
        Ok(())
    }

    fn write_header(&self, out: &mut String, md: &ModelDescription, origin: &str) {
        let id = &md.co_simulation.model_identifier;
        let categories: Vec<&str> = md
            .log_categories
            .iter()
            .flat_map(|c| &c.categories)
            .map(|c| c.name.as_str())
            .collect();
        let de = &md.default_experiment;
        let _ = write!(
            out,
            "// Generated by fmi2_codegen from {origin}. Do not edit.\n\
             #[allow(unused_imports)]\n\
             use ::fmi2_slave::{{Causality, Initial, Kind, ModelError, Start, Store, ValueReference, Variability, Variable}};\n\n\
             /// The `modelIdentifier` (name of the binary).\n\
             pub const MODEL_IDENTIFIER: &str = {id:?};\n\
             /// The `guid` that `fmi2Instantiate` must be given.\n\
             pub const GUID: &str = {:?};\n\
             /// The declared `LogCategories`.\n\
             pub const LOG_CATEGORIES: &[&str] = &{categories:?};\n\
             /// `DefaultExperiment/@tolerance`: used when the master defines none.\n\
             pub const DEFAULT_TOLERANCE: f64 = {:?};\n\
             /// `DefaultExperiment/@stepSize` [s].\n\
             pub const DEFAULT_STEP_SIZE: f64 = {:?};\n\n",
            md.guid, de.tolerance, de.step_size
        );
    }

    /// Writes the enums for the `Enumeration` types the variables use; returns, per type
    /// name, the Rust path and the items.
    fn write_enumerations<'a>(
        &self,
        out: &mut String,
        vars: &[Var],
        types: &BTreeMap<&str, &'a SimpleType>,
        origin: &str,
    ) -> Result<BTreeMap<String, (String, &'a [Item])>, String> {
        let mut enums = BTreeMap::new();
        for v in vars.iter().filter(|v| v.base == Base::Enumeration) {
            let Some(declared) = v.attrs.declared_type.as_deref() else {
                return Err(format!(
                    "{origin}: Enumeration '{}' has no declaredType",
                    v.sv.name
                ));
            };
            if enums.contains_key(declared) {
                continue;
            }
            let Some(items) = types
                .get(declared)
                .and_then(|t| t.enumeration.as_ref())
                .map(|e| e.items.as_slice())
            else {
                return Err(format!(
                    "{origin}: '{}' declares the type '{declared}', which TypeDefinitions lacks",
                    v.sv.name
                ));
            };
            let path = match self.enumerations.get(declared) {
                Some(path) => path.clone(),
                None => {
                    let t = types[declared];
                    let _ = writeln!(out, "/// {}", t.description);
                    let _ = writeln!(
                        out,
                        "#[derive(Debug, Clone, Copy, PartialEq, Eq, ::serde::Serialize, ::serde::Deserialize)]\npub enum {declared} {{"
                    );
                    for item in items {
                        let _ = writeln!(
                            out,
                            "    /// {} ({})\n    {} = {},",
                            item.description,
                            item.name,
                            camel(&item.name),
                            item.value
                        );
                    }
                    let _ = writeln!(out, "}}\n");
                    declared.to_string()
                }
            };
            enums.insert(declared.to_string(), (path, items));
        }
        Ok(enums)
    }

    /// Writes a struct of the variables `pick` selects, its `Default` and its `Store`.
    fn write_store(
        &self,
        out: &mut String,
        name: &str,
        doc: &str,
        vars: &[Var],
        enums: &BTreeMap<String, (String, &[Item])>,
        pick: impl Fn(&Var) -> bool,
    ) -> Result<(), String> {
        // Integer twins have no field of their own: they only add get and set arms.
        let all: Vec<&Var> = vars.iter().filter(|v| pick(v)).collect();
        let picked: Vec<&Var> = all
            .iter()
            .copied()
            .filter(|v| v.twin_of.is_none())
            .collect();
        let rust_type = |v: &Var| -> String {
            match v.base {
                Base::Real => "f64".into(),
                Base::Integer => "i32".into(),
                Base::Boolean => "bool".into(),
                Base::String => "String".into(),
                Base::Enumeration => enums[v.attrs.declared_type.as_deref().unwrap_or("")]
                    .0
                    .clone(),
            }
        };
        let variant = |v: &Var, value: i32| -> Option<String> {
            let (path, items) = &enums[v.attrs.declared_type.as_deref().unwrap_or("")];
            items
                .iter()
                .find(|i| i.value == value)
                .map(|i| format!("{path}::{}", camel(&i.name)))
        };
        let start = |v: &Var| -> Result<String, String> {
            let n = &v.sv.name;
            let id = &v.id;
            Ok(match v.base {
                Base::String => format!("start::{id}.to_string()"),
                Base::Enumeration => {
                    let value: i32 = v
                        .attrs
                        .start
                        .as_deref()
                        .unwrap_or("")
                        .parse()
                        .map_err(|_| format!("Enumeration '{n}' needs an integer start value"))?;
                    variant(v, value).ok_or_else(|| {
                        format!("the start {value} of '{n}' is not an item of its type")
                    })?
                }
                _ => format!("start::{id}"),
            })
        };

        // The struct: plain fields, then each group's struct once.
        let copy = if picked
            .iter()
            .any(|v| v.base == Base::String || v.field.contains('.'))
        {
            ""
        } else {
            "Copy, "
        };
        let _ = writeln!(
            out,
            "/// {doc}\n#[allow(non_snake_case)]\n#[derive(Debug, Clone, {copy}PartialEq, ::serde::Serialize, ::serde::Deserialize)]\npub struct {name} {{"
        );
        let mut groups_used: Vec<&Group> = Vec::new();
        for v in &picked {
            if let Some((group, _)) = v.field.split_once('.') {
                if !groups_used.iter().any(|g| g.field == group) {
                    let g = self
                        .groups
                        .iter()
                        .find(|g| g.field == group)
                        .expect("known group");
                    groups_used.push(g);
                    let _ = writeln!(out, "    pub {}: {},", g.field, g.rust_type);
                }
                continue;
            }
            let unit = v
                .attrs
                .unit
                .as_deref()
                .map(|u| format!(" [{u}]"))
                .unwrap_or_default();
            let _ = writeln!(out, "    /// {}{unit}", v.sv.description);
            let _ = writeln!(out, "    pub {}: {},", v.id, rust_type(v));
        }
        let _ = writeln!(out, "}}\n");

        // Default: the start values.
        let _ = writeln!(
            out,
            "impl Default for {name} {{\n    fn default() -> Self {{\n        {name} {{"
        );
        for g in &groups_used {
            let _ = writeln!(out, "            {}: {} {{", g.field, g.rust_type);
            for v in picked
                .iter()
                .filter(|v| v.field.starts_with(&format!("{}.", g.field)))
            {
                let field = v.field.split_once('.').map(|(_, f)| f).unwrap_or_default();
                let _ = writeln!(out, "                {field}: {},", start(v)?);
            }
            let _ = writeln!(out, "            }},");
        }
        for v in picked.iter().filter(|v| !v.field.contains('.')) {
            let _ = writeln!(out, "            {}: {},", v.field, start(v)?);
        }
        let _ = writeln!(out, "        }}\n    }}\n}}\n");

        // Store: get and set by value reference.
        fn enum_type<'v>(v: &'v Var) -> &'v str {
            v.twin_of
                .as_deref()
                .or(v.attrs.declared_type.as_deref())
                .unwrap_or("")
        }
        let _ = writeln!(out, "impl Store for {name} {{");
        for (base, ty, get_ty) in [
            (Base::Real, "f64", "f64"),
            (Base::Integer, "i32", "i32"),
            (Base::Boolean, "bool", "bool"),
            (Base::String, "&str", "&str"),
        ] {
            let family: Vec<&&Var> = all
                .iter()
                .filter(|v| v.base == base || base == Base::Integer && v.base == Base::Enumeration)
                .collect();
            if family.is_empty() {
                continue;
            }
            let fname = base.name().to_lowercase();
            let _ = writeln!(
                out,
                "    fn get_{fname}(&self, vr: ValueReference) -> Option<{get_ty}> {{\n        Some(match vr {{"
            );
            for v in &family {
                let read = match (v.base, &v.twin_of) {
                    (Base::String, _) => format!("&self.{}", v.field),
                    (Base::Enumeration, _) | (_, Some(_)) => {
                        let (path, items) = &enums[enum_type(v)];
                        let arms: Vec<String> = items
                            .iter()
                            .map(|i| format!("{path}::{} => {}", camel(&i.name), i.value))
                            .collect();
                        format!("match self.{} {{ {} }}", v.field, arms.join(", "))
                    }
                    (_, None) => format!("self.{}", v.field),
                };
                let _ = writeln!(out, "            vr::{} => {read},", v.id);
            }
            let _ = writeln!(out, "            _ => return None,\n        }})\n    }}");
            let _ = writeln!(
                out,
                "    fn set_{fname}(&mut self, vr: ValueReference, value: {ty}) -> Option<Result<(), ModelError>> {{\n        match vr {{"
            );
            for v in &family {
                let write = match (v.base, &v.twin_of) {
                    (Base::String, _) => format!("self.{} = value.to_string()", v.field),
                    (Base::Enumeration, _) | (_, Some(_)) => {
                        let (path, items) = &enums[enum_type(v)];
                        let mut arms: Vec<String> = items
                            .iter()
                            .map(|i| format!("{} => {path}::{}", i.value, camel(&i.name)))
                            .collect();
                        let names: Vec<String> = items
                            .iter()
                            .map(|i| format!("{} ({})", i.value, i.name))
                            .collect();
                        let list = match names.split_last() {
                            Some((last, [])) => last.clone(),
                            Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
                            None => String::new(),
                        };
                        arms.push(format!(
                            "_ => return Some(Err(ModelError(format!(\"{} must be {list}, not {{value}}\"))))",
                            v.sv.name
                        ));
                        format!("self.{} = match value {{ {} }}", v.field, arms.join(", "))
                    }
                    (_, None) => format!("self.{} = value", v.field),
                };
                let _ = writeln!(out, "            vr::{} => {write},", v.id);
            }
            let _ = writeln!(
                out,
                "            _ => return None,\n        }}\n        Some(Ok(()))\n    }}"
            );
        }
        let _ = writeln!(out, "}}\n");
        Ok(())
    }
}

fn write_value_references(out: &mut String, vars: &[Var]) {
    let _ = writeln!(
        out,
        "/// Value references, named as the variables.\n#[allow(non_upper_case_globals, dead_code)]\npub mod vr {{\n    use super::ValueReference;"
    );
    for v in vars {
        let _ = writeln!(
            out,
            "    /// `{}` ({}, {}, {})\n    pub const {}: ValueReference = {};",
            v.sv.name,
            v.base.name(),
            v.sv.causality,
            v.sv.variability,
            v.id,
            v.sv.value_reference
        );
    }
    let _ = writeln!(out, "}}\n");
}

fn write_starts(out: &mut String, vars: &[Var], origin: &str) -> Result<(), String> {
    let _ = writeln!(
        out,
        "/// Start values, as declared (an Enumeration's as its integer).\n#[allow(non_upper_case_globals, dead_code)]\npub mod start {{"
    );
    for v in vars {
        let Some(s) = v.attrs.start.as_deref() else {
            continue;
        };
        let bad = || format!("{origin}: '{}' has the start value '{s}'", v.sv.name);
        let (ty, value) = match v.base {
            Base::Real => ("f64", format!("{:?}", s.parse::<f64>().map_err(|_| bad())?)),
            Base::Integer | Base::Enumeration => {
                ("i32", s.parse::<i32>().map_err(|_| bad())?.to_string())
            }
            Base::Boolean => match s {
                "true" | "1" => ("bool", "true".into()),
                "false" | "0" => ("bool", "false".into()),
                _ => return Err(bad()),
            },
            Base::String => ("&str", format!("{s:?}")),
        };
        let _ = writeln!(out, "    pub const {}: {ty} = {value};", v.id);
    }
    let _ = writeln!(out, "}}\n");
    Ok(())
}

fn write_table(out: &mut String, vars: &[Var], seen: &BTreeMap<u32, &str>) {
    let max_vr = seen.keys().next_back().copied().unwrap_or(0) as usize;
    let mut index = vec![0u16; max_vr + 1];
    for (i, v) in vars.iter().enumerate() {
        index[v.sv.value_reference as usize] = (i + 1) as u16;
    }
    let _ = writeln!(
        out,
        "/// Position + 1 in `VARIABLES` of each value reference (0: none).\npub static VR_INDEX: &[u16] = &{index:?};\n"
    );
    let _ = writeln!(
        out,
        "/// Every variable of the model description, in its order.\npub static VARIABLES: &[Variable] = &["
    );
    for v in vars {
        let start = match (v.attrs.start.as_deref(), v.base) {
            (None, _) => "None".to_string(),
            (Some(_), Base::Real) => format!("Some(Start::Real(start::{}))", v.id),
            (Some(_), Base::Integer | Base::Enumeration) => {
                format!("Some(Start::Integer(start::{}))", v.id)
            }
            (Some(_), Base::Boolean) => format!("Some(Start::Boolean(start::{}))", v.id),
            (Some(_), Base::String) => format!("Some(Start::String(start::{}))", v.id),
        };
        let initial = match v.sv.initial.as_deref() {
            Some(i) => format!("Some(Initial::{})", camel(i)),
            None => "None".into(),
        };
        let _ = writeln!(
            out,
            "    Variable {{ name: {:?}, vr: {}, kind: Kind::{}, causality: Causality::{}, \
             variability: Variability::{}, initial: {initial}, start: {start} }},",
            v.sv.name,
            v.sv.value_reference,
            v.base.name(),
            camel(&v.sv.causality),
            camel(&v.sv.variability),
        );
    }
    let _ = writeln!(out, "];\n");
}

/// The outputs and calculated parameters: what the model computes and a master reads.
fn write_outputs(out: &mut String, vars: &[Var]) {
    let computed: Vec<&Var> = vars
        .iter()
        .filter(|v| matches!(v.sv.causality.as_str(), "output" | "calculatedParameter"))
        .collect();
    let _ = writeln!(
        out,
        "/// What the model computes: its outputs and calculated parameters.\n#[allow(non_camel_case_types)]\n#[derive(Debug, Clone, Copy, PartialEq, Eq)]\npub enum Output {{"
    );
    for v in &computed {
        let unit = v
            .attrs
            .unit
            .as_deref()
            .map(|u| format!(" [{u}]"))
            .unwrap_or_default();
        let _ = writeln!(out, "    /// {}{unit}\n    {},", v.sv.description, v.id);
    }
    let _ = writeln!(
        out,
        "}}\n\nimpl Output {{\n    /// The computed variable with value reference `vr`.\n    pub fn of(vr: ValueReference) -> Option<Output> {{\n        Some(match vr {{"
    );
    for v in &computed {
        let _ = writeln!(out, "            vr::{0} => Output::{0},", v.id);
    }
    let _ = writeln!(
        out,
        "            _ => return None,\n        }})\n    }}\n}}"
    );
}

/// The interfaces offered and the continuous states: each variable with a `derivative`
/// attribute is the derivative of the state it names, in the order of `ModelVariables`.
fn write_states(
    out: &mut String,
    md: &ModelDescription,
    vars: &[Var],
    origin: &str,
) -> Result<(), String> {
    let cs = &md.co_simulation;
    let dd = cs.provides_directional_derivative();
    let interpolates = cs.can_interpolate_inputs();
    let max_order = cs
        .max_output_derivative_order()
        .map_err(|e| format!("{origin}: {e}"))?;
    if let Some(me) = &md.model_exchange {
        if me.model_identifier != cs.model_identifier {
            return Err(format!(
                "{origin}: ModelExchange's modelIdentifier '{}' is not CoSimulation's '{}' (one binary serves both)",
                me.model_identifier, cs.model_identifier
            ));
        }
        if me.provides_directional_derivative() != dd {
            return Err(format!(
                "{origin}: providesDirectionalDerivative differs between ModelExchange and CoSimulation"
            ));
        }
    }
    let mut states = Vec::new();
    let mut derivatives = Vec::new();
    for v in vars {
        let Some(index) = v.attrs.derivative else {
            continue;
        };
        let state = index
            .checked_sub(1)
            .and_then(|i| vars.get(i))
            .filter(|s| s.base == Base::Real && v.base == Base::Real)
            .ok_or_else(|| {
                format!(
                    "{origin}: '{}' is the derivative of variable {index}, which is no Real variable",
                    v.sv.name
                )
            })?;
        states.push(state.sv.value_reference);
        derivatives.push(v.sv.value_reference);
    }
    if md.model_exchange.is_some() == states.is_empty() {
        return Err(format!(
            "{origin}: Model Exchange needs continuous states (variables with a derivative attribute), and states need Model Exchange"
        ));
    }
    let _ = writeln!(
        out,
        "\n/// Whether the model description offers Model Exchange (`<ModelExchange>`).\n\
         pub const MODEL_EXCHANGE: bool = {};\n\
         /// `providesDirectionalDerivative`.\n\
         pub const PROVIDES_DIRECTIONAL_DERIVATIVE: bool = {dd};\n\
         /// `canInterpolateInputs` (Co-Simulation).\n\
         pub const CAN_INTERPOLATE_INPUTS: bool = {interpolates};\n\
         /// `maxOutputDerivativeOrder` (Co-Simulation).\n\
         pub const MAX_OUTPUT_DERIVATIVE_ORDER: i32 = {max_order};\n\
         /// The continuous states' value references, in the order of their derivatives.\n\
         pub static STATES: &[ValueReference] = &{states:?};\n\
         /// The value reference of each state's derivative (`derivative` attribute).\n\
         pub static DERIVATIVES: &[ValueReference] = &{derivatives:?};",
        md.model_exchange.is_some()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{g}">
  <CoSimulation modelIdentifier="M"/>
  <TypeDefinitions>
    <SimpleType name="Law"><Enumeration>
      <Item name="exact" value="1"/><Item name="rational_fit" value="2"/>
    </Enumeration></SimpleType>
  </TypeDefinitions>
  <DefaultExperiment tolerance="1e-9" stepSize="2e-8"/>
  <ModelVariables>
    <ScalarVariable name="F" valueReference="1" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="x" valueReference="2" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="m" valueReference="3" causality="parameter" variability="fixed"><Real start="2.5"/></ScalarVariable>
    <ScalarVariable name="law" valueReference="4" causality="parameter" variability="fixed"><Enumeration declaredType="Law" start="2"/></ScalarVariable>
    <ScalarVariable name="text" valueReference="5" causality="parameter" variability="fixed"><String start="a b"/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#;

    #[test]
    fn the_guid_is_the_fingerprint_of_the_rest_of_the_file() {
        let e = check_guid(XML, "m.xml").unwrap_err();
        let want = fingerprint(XML);
        assert_eq!(
            e,
            format!(
                "m.xml: guid \"{{g}}\" is not the fingerprint of the file's content (it changed): set guid=\"{want}\""
            )
        );
        let fixed = XML.replace("guid=\"{g}\"", &format!("guid=\"{want}\""));
        assert_eq!(check_guid(&fixed, "m.xml"), Ok(()));
        // the guid's own value, and CRLF line ends, do not enter it; any other byte does
        assert_eq!(fingerprint(&fixed), want);
        assert_eq!(fingerprint(&fixed.replace('\n', "\r\n")), want);
        let edited = fixed.replace("start=\"2.5\"", "start=\"2.6\"");
        assert_ne!(fingerprint(&edited), want);
        assert!(check_guid(&edited, "m.xml").is_err());
        assert_eq!(want.len(), 38);
        assert!(want.starts_with('{') && want.ends_with('}'));
    }

    #[test]
    fn typed_items_follow_the_xml() {
        let code = Generator::new().generate(XML, "m.xml").unwrap();
        for expected in [
            "pub const m: f64 = 2.5;",
            "pub const law: i32 = 2;",
            "pub enum Law {",
            "RationalFit = 2,",
            "pub m: f64,",
            "pub law: Law,",
            "law: Law::RationalFit,",
            "pub text: String,",
            "pub F: f64,",
            "vr::x => Output::x,",
            "law must be 1 (exact) or 2 (rational_fit), not {value}",
        ] {
            assert!(code.contains(expected), "missing {expected:?} in\n{code}");
        }
    }

    #[test]
    fn a_group_member_missing_from_the_xml_stops_the_build() {
        static MEMBERS: [(&str, &str); 2] = [("m", "mass"), ("E", "youngs_modulus")];
        let g = Generator::new().group(Group {
            field: "mechanism",
            rust_type: "Mech",
            members: &MEMBERS,
        });
        let e = g.generate(XML, "m.xml").unwrap_err();
        assert!(e.contains("'E'"), "{e}");
    }

    #[test]
    fn states_and_derivatives_come_from_the_derivative_attributes() {
        let code = Generator::new().generate(XML, "m.xml").unwrap();
        assert!(
            code.contains("pub const MODEL_EXCHANGE: bool = false;"),
            "{code}"
        );
        assert!(
            code.contains("pub static STATES: &[ValueReference] = &[];"),
            "{code}"
        );
        let me = XML
            .replace(
                r#"<CoSimulation modelIdentifier="M"/>"#,
                r#"<ModelExchange modelIdentifier="M" providesDirectionalDerivative="true"/>
  <CoSimulation modelIdentifier="M" providesDirectionalDerivative="true"/>"#,
            )
            .replace(
                "</ModelVariables>",
                r#"<ScalarVariable name="der(x)" valueReference="6"><Real derivative="2"/></ScalarVariable>
  </ModelVariables>"#,
            );
        let code = Generator::new().generate(&me, "m.xml").unwrap();
        for expected in [
            "pub const MODEL_EXCHANGE: bool = true;",
            "pub const PROVIDES_DIRECTIONAL_DERIVATIVE: bool = true;",
            "pub static STATES: &[ValueReference] = &[2];",
            "pub static DERIVATIVES: &[ValueReference] = &[6];",
            "pub const der_x: ValueReference = 6;",
            r#"Variable { name: "der(x)", vr: 6,"#,
        ] {
            assert!(code.contains(expected), "missing {expected:?} in\n{code}");
        }
        // a derivative of a variable that is not there, and ME without states
        let e = Generator::new()
            .generate(
                &me.replace(r#"derivative="2""#, r#"derivative="9""#),
                "m.xml",
            )
            .unwrap_err();
        assert!(e.contains("'der(x)'"), "{e}");
        let e = Generator::new()
            .generate(&me.replace(r#" derivative="2""#, ""), "m.xml")
            .unwrap_err();
        assert!(e.contains("Model Exchange needs continuous states"), "{e}");
        // two names that become one identifier
        let e = Generator::new()
            .generate(&me.replace(r#"name="der(x)""#, r#"name="x)""#), "m.xml")
            .unwrap_err();
        assert!(e.contains("Rust name 'x'"), "{e}");
    }

    #[test]
    fn an_integer_twin_reads_and_writes_the_enumeration_field() {
        let twin = r#"<ScalarVariable name="law_int" valueReference="9" causality="parameter" variability="fixed"><Integer start="2" min="1" max="2"/></ScalarVariable>
  </ModelVariables>"#;
        let xml = XML.replace("</ModelVariables>", twin);
        let g = Generator::new().integer_twin("law_int", "law");
        let code = g.generate(&xml, "m.xml").unwrap();
        for expected in [
            "pub const law_int: ValueReference = 9;",
            "vr::law_int => match self.law { Law::Exact => 1, Law::RationalFit => 2 },",
            concat!(
                "vr::law_int => self.law = match value { 1 => Law::Exact, 2 => Law::RationalFit, ",
                r#"_ => return Some(Err(ModelError(format!("law_int must be 1 (exact) or 2 (rational_fit), not {value}")))) },"#
            ),
            r#"Variable { name: "law_int", vr: 9, kind: Kind::Integer,"#,
        ] {
            assert!(code.contains(expected), "missing {expected:?} in\n{code}");
        }
        // no field of its own
        assert!(!code.contains("pub law_int:"), "{code}");
        assert!(!code.contains("law_int: start::"), "{code}");
        // what the XML must say of the pair
        for (from, to, why) in [
            (r#"start="2" min"#, r#"start="1" min"#, "start value"),
            (r#"max="2""#, r#"max="3""#, "min and max"),
            (
                r#"<Integer start="2" min="1" max="2"/>"#,
                r#"<Real start="2"/>"#,
                "must be an Integer",
            ),
            (
                r#"valueReference="9" causality="parameter""#,
                r#"valueReference="9" causality="input""#,
                "causality",
            ),
        ] {
            let e = g.generate(&xml.replace(from, to), "m.xml").unwrap_err();
            assert!(e.contains("'law_int'") && e.contains(why), "{why}: {e}");
        }
        let e = Generator::new()
            .integer_twin("missing_int", "law")
            .generate(XML, "m.xml")
            .unwrap_err();
        assert!(e.contains("'missing_int'"), "{e}");
    }

    #[test]
    fn duplicate_value_references_stop_the_build() {
        let xml = XML.replace("valueReference=\"2\"", "valueReference=\"1\"");
        let e = Generator::new().generate(&xml, "m.xml").unwrap_err();
        assert!(e.contains("valueReference 1"), "{e}");
    }
}
