// Texturing a mesh from posed photos (Waechter, Moehrle and Goesele, "Let
// there be color! Large-scale texturing of 3D reconstructions", ECCV 2014):
// view selection (view_selection.h), charts and atlas (texture_atlas.h),
// global seam leveling (seam_leveling.h), then OBJ + MTL or PLY with wedge
// UVs and PNG atlases.
//
// Memory: the mesh, its Embree scene, the per-(face, photo) candidates and
// the atlases, plus one decoded photo per worker thread: photos are read
// once for the data terms and dropped, and the selected ones read again,
// one per thread at a time, to fill their charts.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "libmesh/colmap_model.h"
#include "libmesh/image_io.h"
#include "libmesh/json_io.h"
#include "libmesh/mesh.h"
#include "libmesh/progress.h"
#include "librender/seam_leveling.h"
#include "librender/texture_atlas.h"
#include "librender/view_selection.h"

namespace meshloc::render {

struct TextureOptions {
  // View selection: faces crossing a photo's border are cut along it
  // (clip_at_photo_borders), the others seen only in part split at
  // midpoints for at most 4 rounds down to 16 px (not ViewSelectionOptions'
  // 6 rounds down to 4 px, which made 4-13x the faces, mostly slivers along
  // photo borders). Measured on the default synthetic dataset
  // (docs/TEXTURE.md) against midpoint splits alone at 32 px / 3 rounds:
  // 16 % fewer faces, the untextured part of the seen area 8.1 -> 5.1 %,
  // held-out PSNR +0.3 dB raw, +0.1 dB after the gain; midpoint splits
  // alone at 16 px / 4 rounds made twice the faces for the same area.
  ViewSelectionOptions view_selection = [] {
    ViewSelectionOptions o;
    o.max_split_levels = 4;
    o.min_split_px = 16.0;
    o.clip_at_photo_borders = true;
    return o;
  }();
  AtlasOptions atlas;
  bool seam_leveling = true;
  SeamLevelingOptions leveling;
  int num_threads = 0;  // 0 = all cores; also used for view selection

  // Throws meshloc::Error naming the bad field.
  void Check() const;
  Json ToJson() const;
};

struct TextureReport {
  ViewSelectionReport view_selection;
  SeamLevelingReport leveling;
  uint64_t num_faces = 0;  // of the refined mesh (view_selection.input_faces before)
  uint64_t num_views = 0;
  uint64_t views_used = 0;
  uint64_t num_photo_charts = 0;
  uint64_t num_untextured_patches = 0;
  std::vector<std::pair<int, int>> atlas_sizes;
  double rect_fill_ratio = 0.0;  // packed rectangles / atlas area
  double face_fill_ratio = 0.0;  // face triangles / atlas area
  // Surface area (mesh units^2) of all faces and of the faces left with
  // their vertex colors; the fraction of the area some photo sees (whole or
  // in part, view_selection.seen_area) that is left untextured.
  double total_area = 0.0;
  double untextured_area = 0.0;
  double untextured_area_fraction = 0.0;
  double seen_untextured_area_fraction = 0.0;
  double atlas_seconds = 0.0;  // layout, packing and filling
  double seconds = 0.0;        // the whole bake

  Json ToJson() const;
};

struct TexturedMesh {
  // The input mesh, refined where photos see faces only in part
  // (RefineForViews), with wedge UVs and one texture per face (every face:
  // the untextured ones point at their vertex-colored patch); texture paths
  // are set by WriteTexturedMesh.
  mesh::Mesh mesh;
  std::vector<uint32_t> source_face;   // per face: the input face it is part of
  std::vector<mesh::ImageU8> atlases;  // RGB
  std::vector<int32_t> labels;         // per face of `mesh`: photo index or -1
};

// The photos of a COLMAP model, ascending image id, with paths under
// `images_dir`. Checks every image before any work: the file must be a
// readable image whose size equals its camera's; throws meshloc::Error
// naming the image ("image 3 'a.jpg'") and the file otherwise.
std::vector<TextureView> ViewsFromColmap(const mesh::ColmapModel& model, const std::string& images_dir);

// Throws meshloc::Error naming `source` for a mesh without faces or one that
// fails Mesh::Validate, and whatever the steps throw (a photo that cannot be
// read or whose size differs from its camera's). `progress` is called with
// (photos done, 2 x photos) over the two passes over the photos.
TexturedMesh BakeTexture(const mesh::Mesh& mesh,
                         const std::vector<TextureView>& views,
                         const TextureOptions& options,
                         TextureReport* report = nullptr,
                         const ProgressCallback& progress = nullptr,
                         const std::string& source = "");

// Throws meshloc::Error unless `path` ends in .obj or .ply (case-insensitive).
void CheckTexturedMeshPath(const std::string& path);

// Writes the atlases as "<stem>_atlas<i>.png" beside `path` and the mesh
// (OBJ + MTL, or PLY with texcoord / texnumber and TextureFile comments)
// referencing them by file name; every file atomically, and the atlases
// removed again when the mesh cannot be written. Sets textured->mesh's
// texture paths. Returns the paths written, atlases first.
std::vector<std::string> WriteTexturedMesh(TexturedMesh* textured, const std::string& path);

}  // namespace meshloc::render
