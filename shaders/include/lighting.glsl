// The illustration's light rig, fixed to the viewer so a rotating cell stays
// lit the same way (paper Fig. 1: light from the upper left). All vectors are
// in eye space, pointing away from the surface.

const vec3 KEY_LIGHT = normalize(vec3(-0.45, 0.65, 0.62));
const vec3 FILL_LIGHT = normalize(vec3(0.6, -0.35, 0.7));
const float FILL_STRENGTH = 0.25;
const float RIM_STRENGTH = 0.18;

// Blinn-Phong from the key and fill lights plus a view-dependent rim, for a
// surface of linear `albedo` with normal `n` seen along `v` (towards the eye).
vec3 shadeBlinnPhong(vec3 albedo, vec3 n, vec3 v, float ambient, float specular, float shininess) {
    float key = max(dot(n, KEY_LIGHT), 0.0);
    float fill = max(dot(n, FILL_LIGHT), 0.0) * FILL_STRENGTH;
    vec3 h = normalize(KEY_LIGHT + v);
    // Energy-normalised so shininess changes the highlight's size, not its power.
    float normalisation = (shininess + 8.0) / 25.1327; // 8 pi
    float highlight = key > 0.0 ? pow(max(dot(n, h), 0.0), shininess) * normalisation : 0.0;
    float rim = pow(1.0 - max(dot(n, v), 0.0), 3.0) * RIM_STRENGTH;
    return albedo * (ambient + key + fill) + vec3(specular * highlight * key + rim);
}
