/* library_shared.h: helper functions every shader of the library includes. */

#include "library_constants.h"

// Luminance with the library's weights.
float luma(Color c)
{
    return LUMA_RED * c.r + LUMA_GREEN * c.g + LUMA_BLUE * c.b;
}

// 1 on the even cells of a checkerboard of `tiles` cells per unit, 0 on the odd ones.
float checker_parity(float2 uv, float tiles)
{
    float2 cell = floor(uv * tiles);
    return fmod(abs(cell.x + cell.y), 2.0) < 0.5 ? 1.0 : 0.0;
}

// The shading normal turned towards the incoming ray (bare state names work in global functions).
float3 forward_normal()
{
    return dot(normal, direction) > 0.0 ? -normal : normal;
}
