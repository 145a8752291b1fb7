// Names and conventions of the grids in a caustics .vdb file (docs/grid-format.md is the
// authority). Shared by the baker (writer) and the renderer (reader).
//
// All grids share one transform: a uniform linear transform with voxel size h, voxel (i,j,k)
// centred at world position (i*h, j*h, k*h) (OpenVDB convention: index-space centre at integers).
// GridClass is fog volume; background 0; inactive voxels mean "no specular flux here".
#pragma once

namespace caustic::grids {

// float, W/m^2: fluence rate phi = sum over beams of flux density E, averaged over the RGB bands.
inline constexpr const char* kFluence = "fluence";
// Vec3f, W/m^2 per RGB band: phi per band (vector type: invariant).
inline constexpr const char* kFluenceRgb = "fluence_rgb";
// Vec3f, W/m^2: flux vector F = sum over beams of E * d (band average), d the unit propagation
// direction (vector type: contravariant relative). Irradiance on a surface with normal n is
// max(0, -F.n) when all beams arrive from the front side.
inline constexpr const char* kFlux = "flux";
inline constexpr const char* kFluxModelError = "flux_model_error";  // optional (caustic-bake --error-grid)
// float, 1/scene unit: the extinction sigma_t (band mean) the bake used, active in media and
// absorbing glass (only in scenes that have them); per-band coefficients are in the metadata
// (caustic_medium<i>_sigma_a, _sigma_s, _g).
inline constexpr const char* kExtinction = "extinction";

// File-level metadata keys.
inline constexpr const char* kMetaUnits = "caustic_units";
inline constexpr const char* kMetaVersion = "caustic_program_version";
inline constexpr const char* kMetaFormatVersion = "caustic_grid_format_version";
inline constexpr int kGridFormatVersion = 1;
// bool (issue 32): true when the bake stored the light that has only crossed index-matched
// boundaries (bake.store_direct_light_in_media), i.e. the direct light inside bounded media; a
// renderer that reads it adds no direct light through such boundaries. Absent or false: the grids
// hold only light with a real specular event (a mirror or glass).
inline constexpr const char* kMetaDirectLightStored = "caustic_direct_light_stored";
// Frames of a sequence (caustic-bake --frames, issue 29), only in their files: the frame number
// (int), the time it stands for (double, seconds: number / rate, where a glTF file's animations
// were sampled) and the frame rate (double, frames per second).
inline constexpr const char* kMetaFrame = "caustic_frame";
inline constexpr const char* kMetaFrameTime = "caustic_frame_time";
inline constexpr const char* kMetaFrameRate = "caustic_frame_rate";

}  // namespace caustic::grids
