//! Colour names of scene files (`red`, `#3a7bd5`) as RGB.

/// The RGB of a colour name or `#rrggbb`; None for a name this table does not know.
pub fn parse(name: &str) -> Option<[u8; 3]> {
    let n = name.trim().to_ascii_lowercase();
    if let Some(hex) = n.strip_prefix('#') {
        if hex.len() != 6 || !hex.chars().all(|c| c.is_ascii_hexdigit()) {
            return None;
        }
        let v = u32::from_str_radix(hex, 16).ok()?;
        return Some([(v >> 16) as u8, (v >> 8) as u8, v as u8]);
    }
    Some(match n.replace(['_', '-', ' '], "").as_str() {
        "red" => [200, 30, 35],
        "darkred" | "maroon" => [120, 20, 25],
        "green" => [40, 160, 60],
        "darkgreen" => [20, 90, 35],
        "blue" => [35, 80, 200],
        "lightblue" | "skyblue" => [120, 180, 235],
        "navy" | "darkblue" => [20, 30, 100],
        "yellow" => [240, 210, 30],
        "orange" => [240, 130, 30],
        "purple" | "violet" => [130, 50, 160],
        "pink" => [240, 140, 180],
        "black" => [25, 25, 25],
        "white" => [245, 245, 245],
        "grey" | "gray" => [130, 130, 130],
        "lightgrey" | "lightgray" => [190, 190, 190],
        "darkgrey" | "darkgray" => [70, 70, 70],
        "silver" | "metal" => [175, 180, 186],
        "brown" => [120, 80, 45],
        "cardboard" | "tan" => [190, 150, 100],
        "wood" | "oak" => [160, 115, 70],
        "beige" | "cream" => [225, 210, 180],
        "cyan" | "teal" => [30, 170, 180],
        "gold" => [210, 170, 50],
        "caramel" => [150, 70, 30],
        _ => return None,
    })
}

/// A colour for `name`, or `fallback` when it is missing or unknown.
pub fn or(name: Option<&str>, fallback: [u8; 3]) -> [u8; 3] {
    name.and_then(parse).unwrap_or(fallback)
}
