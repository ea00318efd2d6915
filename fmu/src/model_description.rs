//! `modelDescription.xml` made from [`VARIABLES`].

use crate::variables::{guid, Causality, Start, Ty, Variable, UNITS, VARIABLES};
use crate::{LOG_CATEGORIES, MODEL_IDENTIFIER};
use std::fmt::Write as _;

/// XML attribute escaping.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The shortest decimal that reads back as the same f64.
fn real(x: f64) -> String {
    format!("{x:?}")
}

fn unit_definitions(out: &mut String) {
    out.push_str("  <UnitDefinitions>\n");
    for (name, [kg, m, s], factor) in UNITS {
        let mut base = String::new();
        for (sym, e) in [("kg", kg), ("m", m), ("s", s)] {
            if e != 0 {
                let _ = write!(base, " {sym}=\"{e}\"");
            }
        }
        if factor != 1.0 {
            let _ = write!(base, " factor=\"{}\"", real(factor));
        }
        let _ = writeln!(out, "    <Unit name=\"{}\"><BaseUnit{base}/></Unit>", esc(name));
    }
    out.push_str("  </UnitDefinitions>\n");
}

/// The FMI 3.0 type that carries `unit`: variables name their unit
/// through `declaredType` (the standard's way, and the one every FMI 3.0
/// reader knows).
fn type_name(unit: &str) -> String {
    format!("Float64_{}", unit.replace('/', "_per_"))
}

/// Units (with, for FMI 3.0, one Float64 type per unit), log categories
/// and the default experiment.
fn common_sections(x: &mut String, exp: &Experiment, type_definitions: bool) {
    unit_definitions(x);
    if type_definitions {
        x.push_str("  <TypeDefinitions>\n");
        for (unit, ..) in UNITS {
            let _ = writeln!(x, "    <Float64Type name=\"{}\" unit=\"{}\"/>", type_name(unit), esc(unit));
        }
        x.push_str("  </TypeDefinitions>\n");
    }
    x.push_str("  <LogCategories>\n");
    for (name, what) in LOG_CATEGORIES {
        let _ = writeln!(x, "    <Category name=\"{name}\" description=\"{}\"/>", esc(what));
    }
    x.push_str("  </LogCategories>\n");
    let _ = writeln!(
        x,
        "  <DefaultExperiment startTime=\"{}\" stopTime=\"{}\" stepSize=\"{}\"/>",
        real(exp.start),
        real(exp.stop),
        real(exp.step)
    );
}

/// The XML declaration and the opening root element of FMI `version`,
/// with the version's identity attributes.
fn root(version: &str, identity: &str) -> String {
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription fmiVersion=\"{version}\" modelName=\"{MODEL_IDENTIFIER}\" {identity} \
description=\"On-board guidance executive: navigation timeline, target / differential guidance, linear OD filter\" \
version=\"{v}\" generationTool=\"guidance-core fmu {v}\" variableNamingConvention=\"structured\">\n",
        v = env!("CARGO_PKG_VERSION")
    )
}

/// The start attribute of a parameter or input.
fn start_attribute(v: &Variable) -> String {
    match v.start {
        Start::Real(r) => format!(" start=\"{}\"", real(r)),
        Start::Integer(i) => format!(" start=\"{i}\""),
        Start::Boolean(b) => format!(" start=\"{b}\""),
        Start::String(s) => format!(" start=\"{}\"", esc(s)),
        Start::Binary => " start=\"\"".to_string(),
    }
}

/// The time span and step a master should use by default.
#[derive(Debug, Clone, Copy)]
pub struct Experiment {
    /// Plan start, TDB s past J2000.
    pub start: f64,
    /// Plan end.
    pub stop: f64,
    /// Communication step, s.
    pub step: f64,
}

/// The FMI 2.0 co-simulation model description.
pub fn fmi2(exp: &Experiment) -> String {
    let mut x = root("2.0", &format!("guid=\"{}\" numberOfEventIndicators=\"0\"", guid()));
    let _ = writeln!(
        x,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" canHandleVariableCommunicationStepSize=\"true\" \
canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" canNotUseMemoryManagementFunctions=\"true\" \
canInterpolateInputs=\"false\" maxOutputDerivativeOrder=\"0\" canRunAsynchronuously=\"false\" providesDirectionalDerivative=\"false\"/>"
    );
    common_sections(&mut x, exp, false);
    x.push_str("  <ModelVariables>\n");
    for (k, v) in VARIABLES.iter().enumerate() {
        let (causality, variability, initial) = match (v.causality, v.start.ty()) {
            (Causality::Parameter, _) => ("parameter", "fixed", Some("exact")),
            (Causality::Input, _) => ("input", "discrete", None),
            (Causality::Output, _) => ("output", "discrete", Some("calculated")),
        };
        let _ = write!(
            x,
            "    <!-- index {} -->\n    <ScalarVariable name=\"{}\" valueReference=\"{k}\" causality=\"{causality}\" variability=\"{variability}\"{} description=\"{}\">",
            k + 1,
            esc(v.name),
            initial.map_or(String::new(), |i| format!(" initial=\"{i}\"")),
            esc(v.description)
        );
        let start = if v.causality == Causality::Output { String::new() } else { start_attribute(v) };
        let unit = if v.unit.is_empty() { String::new() } else { format!(" unit=\"{}\"", esc(v.unit)) };
        let elem = match v.start.ty() {
            Ty::Real => format!("<Real{unit}{start}/>"),
            Ty::Integer => format!("<Integer{start}/>"),
            Ty::Boolean => format!("<Boolean{start}/>"),
            Ty::String | Ty::Binary => format!("<String{start}/>"),
        };
        let _ = writeln!(x, "{elem}</ScalarVariable>");
    }
    x.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    let outputs: Vec<usize> = VARIABLES.iter().enumerate().filter(|(_, v)| v.causality == Causality::Output).map(|(k, _)| k + 1).collect();
    for k in &outputs {
        let _ = writeln!(x, "      <Unknown index=\"{k}\"/>");
    }
    x.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    for k in &outputs {
        let _ = writeln!(x, "      <Unknown index=\"{k}\"/>");
    }
    x.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    x
}

/// The variable that FMI 3.0 declares as the independent one.
pub const INDEPENDENT: &str = "time";

/// The FMI 3.0 co-simulation model description: the same variables as
/// scalars, `time` as the independent variable.
pub fn fmi3(exp: &Experiment) -> String {
    let mut x = root("3.0", &format!("instantiationToken=\"{}\"", guid()));
    let _ = writeln!(
        x,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" canHandleVariableCommunicationStepSize=\"true\" \
canGetAndSetFMUState=\"true\" canSerializeFMUState=\"true\" providesIntermediateUpdate=\"false\" \
canReturnEarlyAfterIntermediateUpdate=\"false\" hasEventMode=\"false\" maxOutputDerivativeOrder=\"0\" \
providesDirectionalDerivatives=\"false\" providesAdjointDerivatives=\"false\"/>"
    );
    common_sections(&mut x, exp, true);
    x.push_str("  <ModelVariables>\n");
    for (k, v) in VARIABLES.iter().enumerate() {
        let ty = match v.start.ty() {
            Ty::Real => "Float64",
            Ty::Integer => "Int32",
            Ty::Boolean => "Boolean",
            Ty::String => "String",
            Ty::Binary => "Binary",
        };
        let (causality, variability) = match v.causality {
            _ if v.name == INDEPENDENT => ("independent", "continuous"),
            Causality::Parameter => ("parameter", "fixed"),
            Causality::Input => ("input", "discrete"),
            Causality::Output => ("output", "discrete"),
        };
        let unit =
            if v.unit.is_empty() || v.start.ty() != Ty::Real { String::new() } else { format!(" declaredType=\"{}\"", type_name(v.unit)) };
        let head = format!(
            "    <{ty} name=\"{}\" valueReference=\"{k}\" causality=\"{causality}\" variability=\"{variability}\"{unit} description=\"{}\"",
            esc(v.name),
            esc(v.description)
        );
        let has_start = matches!(v.causality, Causality::Parameter | Causality::Input);
        let _ = match (v.start, has_start) {
            (Start::String(s), true) => writeln!(x, "{head}><Start value=\"{}\"/></{ty}>", esc(s)),
            (Start::Binary, true) => writeln!(x, "{head} mimeType=\"application/octet-stream\"><Start value=\"\"/></{ty}>"),
            (_, true) => writeln!(x, "{head}{}/>", start_attribute(v)),
            (_, false) => writeln!(x, "{head}/>"),
        };
    }
    x.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    let outputs: Vec<usize> =
        VARIABLES.iter().enumerate().filter(|(_, v)| v.causality == Causality::Output && v.name != INDEPENDENT).map(|(k, _)| k).collect();
    for k in &outputs {
        let _ = writeln!(x, "    <Output valueReference=\"{k}\"/>");
    }
    for k in &outputs {
        let _ = writeln!(x, "    <InitialUnknown valueReference=\"{k}\"/>");
    }
    x.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    x
}
