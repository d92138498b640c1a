// The raw-data layer's transfer function: a window over the normalised
// intensity, colour ramping from a darker shade to the layer colour, opacity
// proportional to the windowed intensity.

// Darkest shade of the ramp, at the bottom of the window.
const float RAMP_DARK = 0.3;

// Windowed intensity: 0 below level - window / 2, 1 above level + window / 2.
// `window` holds (level - window / 2, 1 / window).
float windowed(float value, vec2 window) {
    return clamp((value - window.x) * window.y, 0.0, 1.0);
}

vec3 rampColour(vec3 colour, float t) {
    return colour * mix(RAMP_DARK, 1.0, t);
}

// Opacity of one step for an opacity `a` per reference length when the step
// is `stepRatio` reference lengths (opacity correction: Engel et al.,
// Real-Time Volume Graphics, 2006, eq. 9.1). pow(0, y > 0) is 0, so a = 1
// stays opaque at any step.
float stepOpacity(float a, float stepRatio) {
    return 1.0 - pow(max(1.0 - a, 0.0), stepRatio);
}
