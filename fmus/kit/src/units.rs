//! SI units the kit knows, with their base-unit exponents for `<UnitDefinitions>`.
//!
//! Names follow the FMI/Modelica convention (`N.m`, `m/s2`, `kg.m2`). A model may only
//! use units listed here, so every modelDescription declares every unit it uses.

/// Exponents of the SI base units (and `rad`) making up a unit, plus a factor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseUnit {
    pub kg: i8,
    pub m: i8,
    pub s: i8,
    pub a: i8,
    pub k: i8,
    pub mol: i8,
    pub cd: i8,
    pub rad: i8,
    pub factor: f64,
}

const fn unit(kg: i8, m: i8, s: i8, rad: i8) -> BaseUnit {
    BaseUnit {
        kg,
        m,
        s,
        a: 0,
        k: 0,
        mol: 0,
        cd: 0,
        rad,
        factor: 1.0,
    }
}

/// The base-unit definition of a unit name, or `None` if the kit does not know it.
pub fn base_unit(name: &str) -> Option<BaseUnit> {
    Some(match name {
        "m" => unit(0, 1, 0, 0),
        "s" => unit(0, 0, 1, 0),
        "kg" => unit(1, 0, 0, 0),
        "rad" => unit(0, 0, 0, 1),
        "Hz" => unit(0, 0, -1, 0),
        "m/s" => unit(0, 1, -1, 0),
        "m/s2" => unit(0, 1, -2, 0),
        "rad/s" => unit(0, 0, -1, 1),
        "rad/s2" => unit(0, 0, -2, 1),
        "N" => unit(1, 1, -2, 0),
        "N.m" => unit(1, 2, -2, 0),
        "N.s" => unit(1, 1, -1, 0),
        "N/m" => unit(1, 0, -2, 0),
        "N.s/m" => unit(1, 0, -1, 0),
        "N.m.s/rad" => unit(1, 2, -1, -1),
        "J" => unit(1, 2, -2, 0),
        "J/kg" => unit(0, 2, -2, 0),
        "W" => unit(1, 2, -3, 0),
        "kg.m2" => unit(1, 2, 0, 0),
        "kg/m3" => unit(1, -3, 0, 0),
        "m2" => unit(0, 2, 0, 0),
        "1/s" => unit(0, 0, -1, 0),
        "1/s2" => unit(0, 0, -2, 0),
        "1/s3" => unit(0, 0, -3, 0),
        "s/m" => unit(0, -1, 1, 0),
        _ => return None,
    })
}

/// The display unit a tool shows a unit in, with its factor (display = factor x
/// value): angles in degrees. Every variable of such a unit gets it as its
/// `displayUnit`; the value exchanged stays SI.
pub fn display_unit(name: &str) -> Option<(&'static str, f64)> {
    const DEG: f64 = 180.0 / std::f64::consts::PI;
    match name {
        "rad" => Some(("deg", DEG)),
        "rad/s" => Some(("deg/s", DEG)),
        "rad/s2" => Some(("deg/s2", DEG)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_units_are_consistent() {
        // N.m = N * m, W = J / s
        let n = base_unit("N").unwrap();
        let nm = base_unit("N.m").unwrap();
        assert_eq!((nm.kg, nm.m, nm.s), (n.kg, n.m + 1, n.s));
        // N.m.s/rad (a rotary damping) = N.m * s / rad
        let b = base_unit("N.m.s/rad").unwrap();
        assert_eq!((b.kg, b.m, b.s, b.rad), (nm.kg, nm.m, nm.s + 1, nm.rad - 1));
        let w = base_unit("W").unwrap();
        let j = base_unit("J").unwrap();
        assert_eq!((w.kg, w.m, w.s), (j.kg, j.m, j.s - 1));
        assert!(base_unit("furlong").is_none());
    }

    #[test]
    fn angles_display_in_degrees() {
        let (name, factor) = display_unit("rad").unwrap();
        assert_eq!(name, "deg");
        assert!((factor * std::f64::consts::FRAC_PI_2 - 90.0).abs() < 1e-12);
        assert_eq!(display_unit("rad/s").unwrap().0, "deg/s");
        assert!(display_unit("m").is_none());
    }
}
