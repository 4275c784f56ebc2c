/* Drives the runtime through the checked-in header, as a C host would: a texture from
 * memory sampled through the function table, a colour converted to a spectrum and back,
 * BSDF helpers, and a failing file load. Prints one result per line for the Rust test. */
#include <stdio.h>
#include "metasl_runtime.h"

int main(void) {
    MslTextureStore *store = msl_texture_store_new();
    /* 2x2 RGBA: red, green / blue, white. */
    float texels[16] = {1, 0, 0, 1, 0, 1, 0, 1, 0, 0, 1, 1, 1, 1, 1, 1};
    uint32_t tex = msl_texture_store_create(store, MSL_TEXTURE_2D, 2, 2, 1, texels, MSL_WRAP_CLAMP,
                                            MSL_FILTER_LINEAR);
    MslRuntimeTable table;
    if (msl_runtime_table_init(&table, store) != 0) return 1;
    printf("abi %u %d\n", table.abi_version, table.size == sizeof(MslRuntimeTable));
    printf("handle %u\n", tex);

    MslColor c;
    table.tex2d(table.host_context, tex, 0.25f, 0.75f, 0, 0, 0, 0, &c);
    printf("texel %.9g %.9g %.9g %.9g\n", c.r, c.g, c.b, c.a);
    table.tex2d(table.host_context, tex, 0.5f, 0.5f, 0, 0, 0, 0, &c);
    printf("centre %.9g %.9g %.9g %.9g\n", c.r, c.g, c.b, c.a);
    table.tex2d(table.host_context, 0, 0.5f, 0.5f, 0, 0, 0, 0, &c);
    printf("unbound %.9g %.9g %.9g %.9g\n", c.r, c.g, c.b, c.a);

    MslSpectrum s;
    table.color_to_spectrum(0.2f, 0.5f, 0.8f, &s);
    printf("spectrum %.9g %.9g %.9g\n", s.samples[0], s.samples[METASL_SPECTRUM_SAMPLES / 2],
           s.samples[METASL_SPECTRUM_SAMPLES - 1]);
    MslColor3 back;
    table.spectrum_to_color(&s, &back);
    printf("back %.9g %.9g %.9g\n", back.r, back.g, back.b);
    printf("luminance %.9g\n", table.spectrum_luminance(&s));
    printf("eval %.9g\n", table.spectrum_eval(&s, 555.0f));

    float pmf[3] = {0.25f, 0.0f, 0.5f};
    uint32_t types[3] = {BSDF_DIFFUSE_REFLECTION, BSDF_GLOSSY_REFLECTION, BSDF_SPECULAR_TRANSMISSION};
    float select = 0.5f, norm = -1.0f;
    int32_t chosen = table.bsdf_choose_component(pmf, types, 3, &select, BSDF_ALL_COMPONENTS, &norm);
    printf("choose %d %.9g %.9g\n", chosen, select, norm);
    printf("check %u\n", table.bsdf_check_type(0, 0, 1, 0, 0, 1, 0, 0, -1, BSDF_ALL_COMPONENTS));

    char error[512] = {0};
    uint32_t missing = msl_texture_store_load(store, "/nonexistent-dir/missing.png", MSL_TEXTURE_2D,
                                              MSL_WRAP_REPEAT, MSL_FILTER_LINEAR, error, sizeof error);
    printf("load %u %s\n", missing, error);

    /* Four lookups at once (a quad kernel's lanes), rows of four lanes: s, t, then zero derivatives. */
    uint32_t handles[4] = {tex, tex, 0, tex};
    float rows[24] = {0.25f, 0.5f, 0.5f, 0.75f, 0.75f, 0.5f, 0.5f, 0.25f};
    float quad[16];
    table.tex_x4(&table, MSL_TEXTURE_2D, handles, rows, quad);
    printf("quad");
    for (int i = 0; i < 16; i++) printf(" %.9g", quad[i]);
    printf("\n");

    msl_texture_store_free(store);
    return 0;
}
