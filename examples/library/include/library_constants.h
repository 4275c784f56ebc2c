/* library_constants.h: the constants the library's shaders share, as object-like macros.
   library_shared.h includes this file, so every shader that includes library_shared.h
   sees these names too. */

// Rec. 709 luminance weights (the built-in luminance() uses the same ones).
#define LUMA_RED 0.2126
#define LUMA_GREEN 0.7152
#define LUMA_BLUE 0.0722
#define LUMA_WEIGHTS float3(LUMA_RED, LUMA_GREEN, LUMA_BLUE)

// Default colours of the generators.
#define WHITE Color(1, 1, 1, 1)
#define BLACK Color(0, 0, 0, 1)
#define HALF_GREY Color(0.5, 0.5, 0.5, 1)

// Cells per texture-space unit of the checkerboard.
#define DEFAULT_TILES 4
