// A shared object that is not a scene: no marion_scene_module().

extern "C" __attribute__((visibility("default"))) int marion_not_a_scene(void) {
    return 42;
}
