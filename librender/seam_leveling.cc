#include "librender/seam_leveling.h"

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>

#include "libmesh/error.h"

namespace meshloc::render {
namespace {

using Key = std::pair<uint32_t, uint32_t>;  // (chart, vertex)

bool IsPhotoChart(const AtlasLayout& layout, int32_t chart) {
  return layout.charts[chart].view >= 0;
}

// The (chart, vertex) incidences of the photo charts, sorted: a variable's
// index is its position.
std::vector<Key> Variables(const mesh::Mesh& mesh, const AtlasLayout& layout) {
  std::vector<Key> keys;
  keys.reserve(3 * mesh.NumFaces());
  for (uint32_t f = 0; f < mesh.NumFaces(); ++f) {
    const int32_t c = layout.face_chart[f];
    if (!IsPhotoChart(layout, c)) continue;
    for (int k = 0; k < 3; ++k) keys.push_back({static_cast<uint32_t>(c), mesh.faces[f][k]});
  }
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  return keys;
}

size_t IndexOf(const std::vector<Key>& keys, Key key) {
  return static_cast<size_t>(std::lower_bound(keys.begin(), keys.end(), key) - keys.begin());
}

// Texel position of vertex v in face f's chart.
Eigen::Vector2f CornerOf(const mesh::Mesh& mesh, const AtlasLayout& layout, uint32_t f, uint32_t v) {
  for (int k = 0; k < 3; ++k) {
    if (mesh.faces[f][k] == v) return layout.corner_texel[3 * f + k];
  }
  return layout.corner_texel[3 * f];
}

struct SeamTerms {
  std::vector<Eigen::Vector3d> color;  // f per variable (valid where count > 0)
  std::vector<int> count;
  std::vector<std::pair<size_t, size_t>> pairs;  // seam constraints (variable a, variable b)
};

SeamTerms SeamColors(const mesh::Mesh& mesh,
                     const std::vector<FaceEdge>& edges,
                     const AtlasLayout& layout,
                     const std::vector<Key>& keys,
                     const std::vector<mesh::ImageU8>& atlases) {
  SeamTerms terms;
  terms.color.assign(keys.size(), Eigen::Vector3d::Zero());
  terms.count.assign(keys.size(), 0);
  constexpr float kSteps[] = {0.0f, 0.125f, 0.25f, 0.375f};
  for (const FaceEdge& e : edges) {
    const int32_t ca = layout.face_chart[e.f0];
    const int32_t cb = layout.face_chart[e.f1];
    if (ca == cb || !IsPhotoChart(layout, ca) || !IsPhotoChart(layout, cb)) continue;
    for (const auto& [face, chart] : {std::pair{e.f0, ca}, std::pair{e.f1, cb}}) {
      const Eigen::Vector2f p0 = CornerOf(mesh, layout, face, e.v0);
      const Eigen::Vector2f p1 = CornerOf(mesh, layout, face, e.v1);
      const mesh::ImageU8& atlas = atlases[layout.charts[chart].rect.atlas];
      for (const auto& [from, to, v] : {std::tuple{p0, p1, e.v0}, std::tuple{p1, p0, e.v1}}) {
        const size_t i = IndexOf(keys, {static_cast<uint32_t>(chart), v});
        for (float t : kSteps) {
          terms.color[i] += SampleBilinear(atlas, from + t * (to - from)).cast<double>();
          ++terms.count[i];
        }
      }
    }
  }
  for (size_t i = 0; i < keys.size(); ++i) {
    if (terms.count[i] > 0) terms.color[i] /= terms.count[i];
  }
  // Pairs of charts meeting at a vertex: keys are sorted by chart, so group
  // the sampled variables by vertex.
  std::vector<std::pair<uint32_t, size_t>> by_vertex;
  for (size_t i = 0; i < keys.size(); ++i) {
    if (terms.count[i] > 0) by_vertex.push_back({keys[i].second, i});
  }
  std::sort(by_vertex.begin(), by_vertex.end());
  for (size_t i = 0; i < by_vertex.size();) {
    size_t j = i;
    while (j < by_vertex.size() && by_vertex[j].first == by_vertex[i].first) ++j;
    for (size_t a = i; a < j; ++a) {
      for (size_t b = a + 1; b < j; ++b) terms.pairs.push_back({by_vertex[a].second, by_vertex[b].second});
    }
    i = j;
  }
  return terms;
}

double MeanJump(const SeamTerms& terms) {
  if (terms.pairs.empty()) return 0.0;
  double sum = 0.0;
  for (const auto& [a, b] : terms.pairs) sum += (terms.color[a] - terms.color[b]).cwiseAbs().mean();
  return sum / static_cast<double>(terms.pairs.size());
}

}  // namespace

void SeamLevelingOptions::Check() const {
  ThrowUnless(std::isfinite(smoothness) && smoothness > 0, {"", -1, "smoothness"}, "must be > 0");
  ThrowUnless(std::isfinite(regularization) && regularization > 0, {"", -1, "regularization"}, "must be > 0");
}

Json SeamLevelingOptions::ToJson() const {
  return Json{{"smoothness", smoothness}, {"regularization", regularization}};
}

Json SeamLevelingReport::ToJson() const {
  return Json{{"num_variables", num_variables},
              {"num_seam_constraints", num_seam_constraints},
              {"mean_jump_before", mean_jump_before},
              {"mean_jump_after", mean_jump_after},
              {"seconds", seconds}};
}

double MeanSeamJump(const mesh::Mesh& mesh,
                    const std::vector<FaceEdge>& edges,
                    const AtlasLayout& layout,
                    const std::vector<mesh::ImageU8>& atlases) {
  const std::vector<Key> keys = Variables(mesh, layout);
  return MeanJump(SeamColors(mesh, edges, layout, keys, atlases));
}

void LevelSeams(const mesh::Mesh& mesh,
                const std::vector<FaceEdge>& edges,
                const AtlasLayout& layout,
                const SeamLevelingOptions& options,
                std::vector<mesh::ImageU8>* atlases,
                SeamLevelingReport* report) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  const std::vector<Key> keys = Variables(mesh, layout);
  const SeamTerms terms = SeamColors(mesh, edges, layout, keys, *atlases);
  const size_t n = keys.size();
  if (report != nullptr) {
    report->num_variables = n;
    report->num_seam_constraints = terms.pairs.size();
    report->mean_jump_before = MeanJump(terms);
    report->mean_jump_after = report->mean_jump_before;
  }
  if (terms.pairs.empty()) {
    if (report != nullptr)
      report->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return;
  }

  // Normal equations M g = r.
  std::vector<Eigen::Triplet<double>> triplets;
  Eigen::MatrixX3d rhs = Eigen::MatrixX3d::Zero(static_cast<Eigen::Index>(n), 3);
  auto add_difference = [&](size_t a, size_t b, double w) {
    triplets.emplace_back(a, a, w);
    triplets.emplace_back(b, b, w);
    triplets.emplace_back(a, b, -w);
    triplets.emplace_back(b, a, -w);
  };
  for (const auto& [a, b] : terms.pairs) {
    // (g_a - g_b) should equal -(f_a - f_b).
    add_difference(a, b, 1.0);
    const Eigen::Vector3d target = terms.color[b] - terms.color[a];
    rhs.row(static_cast<Eigen::Index>(a)) += target.transpose();
    rhs.row(static_cast<Eigen::Index>(b)) -= target.transpose();
  }
  // Within-chart edges, each once.
  std::vector<std::pair<size_t, size_t>> chart_edges;
  for (uint32_t f = 0; f < mesh.NumFaces(); ++f) {
    const int32_t c = layout.face_chart[f];
    if (!IsPhotoChart(layout, c)) continue;
    for (int k = 0; k < 3; ++k) {
      const size_t a = IndexOf(keys, {static_cast<uint32_t>(c), mesh.faces[f][k]});
      const size_t b = IndexOf(keys, {static_cast<uint32_t>(c), mesh.faces[f][(k + 1) % 3]});
      if (a != b) chart_edges.push_back({std::min(a, b), std::max(a, b)});
    }
  }
  std::sort(chart_edges.begin(), chart_edges.end());
  chart_edges.erase(std::unique(chart_edges.begin(), chart_edges.end()), chart_edges.end());
  for (const auto& [a, b] : chart_edges) add_difference(a, b, options.smoothness);
  for (size_t i = 0; i < n; ++i) triplets.emplace_back(i, i, options.regularization);
  Eigen::SparseMatrix<double> system(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(n));
  system.setFromTriplets(triplets.begin(), triplets.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(system);
  ThrowUnless(solver.info() == Eigen::Success, {"", -1, "seam leveling"}, "factorization failed");
  const Eigen::MatrixX3d offsets = solver.solve(rhs);
  ThrowUnless(solver.info() == Eigen::Success && offsets.allFinite(), {"", -1, "seam leveling"}, "solve failed");

  // Apply: per chart, barycentric offsets on the texels its triangles
  // cover, dilated into the rest of its rectangle.
  for (size_t c = 0; c < layout.charts.size(); ++c) {
    const Chart& chart = layout.charts[c];
    if (chart.view < 0) continue;
    const int w = chart.rect.width;
    const int h = chart.rect.height;
    std::vector<Eigen::Vector3f> field(size_t(w) * h, Eigen::Vector3f::Zero());
    std::vector<uint8_t> set(size_t(w) * h, 0);
    std::deque<int> queue;
    const Eigen::Vector2f offset(chart.rect.x, chart.rect.y);
    for (uint32_t f : chart.faces) {
      Eigen::Vector2f p[3];
      Eigen::Vector3f g[3];
      for (int k = 0; k < 3; ++k) {
        p[k] = layout.corner_texel[3 * f + k] - offset;
        g[k] = offsets.row(static_cast<Eigen::Index>(IndexOf(keys, {static_cast<uint32_t>(c), mesh.faces[f][k]})))
                   .transpose()
                   .cast<float>();
      }
      const float area = (p[1] - p[0]).x() * (p[2] - p[0]).y() - (p[1] - p[0]).y() * (p[2] - p[0]).x();
      if (std::abs(area) < 1e-12f) continue;
      const int x0 = std::max(0, static_cast<int>(std::floor(std::min({p[0].x(), p[1].x(), p[2].x()}))));
      const int x1 = std::min(w - 1, static_cast<int>(std::ceil(std::max({p[0].x(), p[1].x(), p[2].x()}))));
      const int y0 = std::max(0, static_cast<int>(std::floor(std::min({p[0].y(), p[1].y(), p[2].y()}))));
      const int y1 = std::min(h - 1, static_cast<int>(std::ceil(std::max({p[0].y(), p[1].y(), p[2].y()}))));
      for (int y = y0; y <= y1; ++y) {
        for (int x = x0; x <= x1; ++x) {
          const Eigen::Vector2f q(x + 0.5f, y + 0.5f);
          auto cross = [](const Eigen::Vector2f& a, const Eigen::Vector2f& b) { return a.x() * b.y() - a.y() * b.x(); };
          const float b0 = cross(p[1] - q, p[2] - q) / area;
          const float b1 = cross(p[2] - q, p[0] - q) / area;
          const float b2 = 1.0f - b0 - b1;
          if (b0 < -1e-4f || b1 < -1e-4f || b2 < -1e-4f) continue;
          const size_t i = size_t(y) * w + x;
          field[i] = b0 * g[0] + b1 * g[1] + b2 * g[2];
          if (!set[i]) {
            set[i] = 1;
            queue.push_back(static_cast<int>(i));
          }
        }
      }
    }
    // Breadth-first dilation: every other texel takes the offset of a
    // nearest (4-connected) covered one.
    while (!queue.empty()) {
      const int i = queue.front();
      queue.pop_front();
      const int x = i % w;
      const int y = i / w;
      const int next[4][2] = {{x - 1, y}, {x + 1, y}, {x, y - 1}, {x, y + 1}};
      for (const auto& nb : next) {
        if (nb[0] < 0 || nb[0] >= w || nb[1] < 0 || nb[1] >= h) continue;
        const size_t j = size_t(nb[1]) * w + nb[0];
        if (set[j]) continue;
        set[j] = 1;
        field[j] = field[i];
        queue.push_back(static_cast<int>(j));
      }
    }
    mesh::ImageU8& atlas = (*atlases)[chart.rect.atlas];
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const Eigen::Vector3f& d = field[size_t(y) * w + x];
        for (int ch = 0; ch < 3; ++ch) {
          uint8_t& texel = atlas.at(chart.rect.x + x, chart.rect.y + y, ch);
          texel = static_cast<uint8_t>(std::clamp(std::lround(texel + d[ch]), 0L, 255L));
        }
      }
    }
  }
  if (report != nullptr) {
    report->mean_jump_after = MeanJump(SeamColors(mesh, edges, layout, keys, *atlases));
    report->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
}

}  // namespace meshloc::render
