#include "libmesh/dataset_manifest.h"

#include <set>
#include <utility>

#include "libmesh/error.h"

namespace meshloc::mesh {
namespace {

constexpr std::pair<DatasetItemKind, const char*> kKindNames[] = {
    {DatasetItemKind::kFile, "file"},
    {DatasetItemKind::kFolder, "folder"},
    {DatasetItemKind::kImages, "images"},
    {DatasetItemKind::kColmapModel, "colmap_model"},
    {DatasetItemKind::kQueryList, "query_list"},
    {DatasetItemKind::kPoses, "poses"},
    {DatasetItemKind::kPairs, "pairs"},
    {DatasetItemKind::kPointCloud, "point_cloud"},
    {DatasetItemKind::kVisibility, "visibility"},
    {DatasetItemKind::kMesh, "mesh"},
    {DatasetItemKind::kJson, "json"},
};

// One JSON object being read: typed getters that name the manifest file and
// the JSON pointer of the field on any problem, and a final check that every
// key was consumed (so a misspelt key is an error, not silently ignored).
class ObjectReader {
 public:
  ObjectReader(const Json& value, std::string pointer, const std::string& file)
      : value_(value), pointer_(std::move(pointer)), file_(file) {
    if (!value_.is_object()) Fail(pointer_, "expected an object");
  }

  [[noreturn]] void Fail(const std::string& pointer, const std::string& message) const {
    throw Error({file_, -1, pointer.empty() ? "/" : pointer}, message);
  }
  std::string Pointer(const std::string& key) const { return pointer_ + "/" + key; }
  const std::string& file() const { return file_; }

  const Json* Find(const std::string& key) {
    used_.insert(key);
    const auto it = value_.find(key);
    return it == value_.end() ? nullptr : &*it;
  }
  const Json& Required(const std::string& key) {
    const Json* v = Find(key);
    if (v == nullptr) Fail(Pointer(key), "missing required field");
    return *v;
  }

  std::string String(const std::string& key, bool required = false) {
    const Json* v = required ? &Required(key) : Find(key);
    if (v == nullptr) return {};
    if (!v->is_string()) Fail(Pointer(key), "expected a string");
    return v->get<std::string>();
  }
  bool Bool(const std::string& key, bool fallback) {
    const Json* v = Find(key);
    if (v == nullptr) return fallback;
    if (!v->is_boolean()) Fail(Pointer(key), "expected true or false");
    return v->get<bool>();
  }
  std::optional<int64_t> Int(const std::string& key) {
    const Json* v = Find(key);
    if (v == nullptr) return std::nullopt;
    if (!v->is_number_integer()) Fail(Pointer(key), "expected an integer");
    return v->get<int64_t>();
  }
  std::optional<double> Number(const std::string& key) {
    const Json* v = Find(key);
    if (v == nullptr) return std::nullopt;
    if (!v->is_number()) Fail(Pointer(key), "expected a number");
    return v->get<double>();
  }
  std::vector<std::string> Strings(const std::string& key) {
    std::vector<std::string> out;
    const Json* v = Find(key);
    if (v == nullptr) return out;
    if (!v->is_array()) Fail(Pointer(key), "expected an array of strings");
    for (size_t i = 0; i < v->size(); ++i) {
      if (!(*v)[i].is_string()) Fail(Pointer(key) + "/" + std::to_string(i), "expected a string");
      out.push_back((*v)[i].get<std::string>());
    }
    return out;
  }
  // Calls f(element, pointer) for each element of an optional array.
  template <typename F>
  void Array(const std::string& key, F&& f) {
    const Json* v = Find(key);
    if (v == nullptr) return;
    if (!v->is_array()) Fail(Pointer(key), "expected an array");
    for (size_t i = 0; i < v->size(); ++i) f((*v)[i], Pointer(key) + "/" + std::to_string(i));
  }

  // Every key must have been asked for; '$'-keys ("$comment") are free.
  void Finish() const {
    for (const auto& [key, unused] : value_.items()) {
      if (!key.empty() && key[0] == '$') continue;
      if (!used_.contains(key)) Fail(Pointer(key), "unknown field '" + key + "'");
    }
  }

 private:
  const Json& value_;
  std::string pointer_;
  const std::string& file_;
  std::set<std::string> used_;
};

DatasetJsonValue ParseJsonValue(const Json& json, const std::string& pointer, const std::string& file) {
  ObjectReader r(json, pointer, file);
  DatasetJsonValue v;
  v.file = r.String("file", true);
  v.pointer = r.String("pointer", true);
  if (v.pointer.empty() || v.pointer[0] != '/')
    r.Fail(r.Pointer("pointer"), "expected a JSON pointer starting with '/'");
  r.Finish();
  return v;
}

DatasetCount ParseCount(const Json& json, const std::string& pointer, const std::string& file) {
  ObjectReader r(json, pointer, file);
  DatasetCount c;
  c.equals = r.Int("equals");
  c.scene_count = r.String("scene_count");
  if (const Json* v = r.Find("from_json")) c.from_json = ParseJsonValue(*v, r.Pointer("from_json"), file);
  if (const Json* v = r.Find("minus_json")) c.minus_json = ParseJsonValue(*v, r.Pointer("minus_json"), file);
  c.verified = r.Bool("verified", true);
  c.note = r.String("note");
  r.Finish();
  const int sources = int(c.equals.has_value()) + int(!c.scene_count.empty()) + int(c.from_json.has_value());
  if (sources != 1) r.Fail(pointer, "a count needs exactly one of 'equals', 'scene_count', 'from_json'");
  if (c.equals && *c.equals < 0) r.Fail(r.Pointer("equals"), "a count cannot be negative");
  return c;
}

DatasetItem ParseItem(const Json& json, const std::string& pointer, const std::string& file) {
  ObjectReader r(json, pointer, file);
  DatasetItem item;
  item.id = r.String("id", true);
  const std::string kind = r.String("kind", true);
  try {
    item.kind = DatasetItemKindFromString(kind);
  } catch (const Error& e) {
    r.Fail(r.Pointer("kind"), e.message());
  }
  item.path = r.String("path", true);
  item.pattern = r.String("pattern");
  item.required = r.Bool("required", true);
  item.format = r.String("format");
  item.description = r.String("description");
  if (const Json* v = r.Find("count")) item.count = ParseCount(*v, r.Pointer("count"), file);
  const std::vector<std::string> models = r.Strings("camera_models");
  for (size_t i = 0; i < models.size(); ++i) {
    try {
      item.camera_models.push_back(CameraModelFromString(models[i]));
    } catch (const Error& e) {
      r.Fail(r.Pointer("camera_models") + "/" + std::to_string(i), e.message());
    }
  }
  item.covers = r.Strings("covers");
  item.required_properties = r.Strings("required_properties");
  item.fix_hint = r.String("fix_hint");
  r.Finish();
  return item;
}

DatasetScene ParseScene(const Json& json, const std::string& pointer, const std::string& file) {
  ObjectReader r(json, pointer, file);
  DatasetScene scene;
  scene.name = r.String("name", true);
  const Json& counts = r.Required("counts");
  if (!counts.is_object()) r.Fail(r.Pointer("counts"), "expected an object of integers");
  for (const auto& [key, value] : counts.items()) {
    if (!value.is_number_integer() || value.get<int64_t>() < 0) {
      r.Fail(r.Pointer("counts") + "/" + key, "expected a non-negative integer");
    }
    scene.counts[key] = value.get<int64_t>();
  }
  scene.unverified_counts = r.Strings("unverified_counts");
  for (size_t i = 0; i < scene.unverified_counts.size(); ++i) {
    if (!scene.counts.contains(scene.unverified_counts[i])) {
      r.Fail(r.Pointer("unverified_counts") + "/" + std::to_string(i),
             "names count '" + scene.unverified_counts[i] + "', which the scene does not have");
    }
  }
  scene.note = r.String("note");
  r.Finish();
  return scene;
}

DatasetPaperSettings ParsePaperSettings(const Json& json, const std::string& pointer, const std::string& file) {
  ObjectReader r(json, pointer, file);
  DatasetPaperSettings s;
  s.retrieval_top_k = static_cast<int>(r.Int("retrieval_top_k").value_or(0));
  s.retrieval = r.String("retrieval");
  if (const Json* v = r.Find("ransac_threshold_px")) {
    if (!v->is_object()) r.Fail(r.Pointer("ransac_threshold_px"), "expected an object feature -> pixels");
    for (const auto& [key, value] : v->items()) {
      if (!value.is_number() || value.get<double>() <= 0) {
        r.Fail(r.Pointer("ransac_threshold_px") + "/" + key, "expected a positive number of pixels");
      }
      s.ransac_threshold_px[key] = value.get<double>();
    }
  }
  s.ransac_min_iterations = static_cast<int>(r.Int("ransac_min_iterations").value_or(0));
  s.ransac_max_iterations = static_cast<int>(r.Int("ransac_max_iterations").value_or(0));
  s.pa_d_vol_m = r.Number("pa_d_vol_m").value_or(0.0);
  s.pa_d_step_m = r.Number("pa_d_step_m").value_or(0.0);
  r.Array("image_max_side_px", [&](const Json& v, const std::string& p) {
    if (!v.is_number_integer() || v.get<int64_t>() < 0) r.Fail(p, "expected a non-negative integer");
    s.image_max_side_px.push_back(v.get<int>());
  });
  s.note = r.String("note");
  r.Finish();
  if (s.retrieval_top_k < 0) r.Fail(r.Pointer("retrieval_top_k"), "cannot be negative");
  if (s.pa_d_step_m < 0 || s.pa_d_vol_m < 0) r.Fail(pointer, "position averaging sizes cannot be negative");
  return s;
}

// A relative '/'-separated path that stays inside the root.
bool IsSafeRelativePath(const std::string& path) {
  if (path.empty() || path[0] == '/') return false;
  size_t start = 0;
  while (start <= path.size()) {
    const size_t end = std::min(path.find('/', start), path.size());
    if (path.substr(start, end - start) == "..") return false;
    start = end + 1;
  }
  return true;
}

}  // namespace

std::string DatasetItemKindToString(DatasetItemKind kind) {
  for (const auto& [k, name] : kKindNames) {
    if (k == kind) return name;
  }
  return "unknown";
}

DatasetItemKind DatasetItemKindFromString(const std::string& name) {
  std::string names;
  for (const auto& [k, n] : kKindNames) {
    if (name == n) return k;
    names += (names.empty() ? "" : ", ") + std::string(n);
  }
  throw Error({}, "unknown item kind '" + name + "' (expected one of " + names + ")");
}

const DatasetItem* DatasetManifest::FindItem(const std::string& id) const {
  for (const DatasetItem& item : items) {
    if (item.id == id) return &item;
  }
  return nullptr;
}

const DatasetScene* DatasetManifest::FindScene(const std::string& scene_name) const {
  for (const DatasetScene& scene : scenes) {
    if (scene.name == scene_name) return &scene;
  }
  return nullptr;
}

void DatasetManifest::Validate() const {
  auto fail = [&](const std::string& pointer, const std::string& message) {
    throw Error({source_path, -1, pointer}, message);
  };
  if (name.empty()) fail("/name", "the manifest needs a name");
  std::set<std::string> ids;
  for (size_t i = 0; i < items.size(); ++i) {
    const DatasetItem& item = items[i];
    const std::string p = "/items/" + std::to_string(i);
    if (item.id.empty()) fail(p + "/id", "empty item id");
    if (!ids.insert(item.id).second) fail(p + "/id", "item id '" + item.id + "' is used twice");
    if (!IsSafeRelativePath(item.path)) {
      fail(p + "/path", "'" + item.path + "' is not a relative path inside the dataset root");
    }
    if (item.kind == DatasetItemKind::kImages && item.pattern.empty()) {
      fail(p + "/pattern", "an images item needs a file-name pattern such as '*.jpg'");
    }
    if (!item.count.scene_count.empty()) {
      if (scenes.empty()) fail(p + "/count/scene_count", "names a scene count but the manifest has no scenes");
      for (size_t s = 0; s < scenes.size(); ++s) {
        if (!scenes[s].counts.contains(item.count.scene_count)) {
          fail("/scenes/" + std::to_string(s) + "/counts",
               "scene '" + scenes[s].name + "' has no count '" + item.count.scene_count + "' (used by item '" +
                   item.id + "')");
        }
      }
    }
    for (const auto& json_value : {item.count.from_json, item.count.minus_json}) {
      if (json_value && !IsSafeRelativePath(json_value->file)) {
        fail(p + "/count", "'" + json_value->file + "' is not a relative path inside the dataset root");
      }
    }
  }
  for (size_t i = 0; i < items.size(); ++i) {
    for (size_t c = 0; c < items[i].covers.size(); ++c) {
      const DatasetItem* covered = FindItem(items[i].covers[c]);
      const std::string p = "/items/" + std::to_string(i) + "/covers/" + std::to_string(c);
      if (items[i].kind != DatasetItemKind::kQueryList) fail(p, "only query_list items cover images");
      if (covered == nullptr) fail(p, "no item with id '" + items[i].covers[c] + "'");
      if (covered->kind != DatasetItemKind::kImages) fail(p, "item '" + covered->id + "' is not an images item");
    }
  }
  std::set<std::string> scene_names;
  for (size_t s = 0; s < scenes.size(); ++s) {
    if (scenes[s].name.empty() || !scene_names.insert(scenes[s].name).second) {
      fail("/scenes/" + std::to_string(s) + "/name", "scene names must be non-empty and unique");
    }
  }
  for (size_t t = 0; t < thresholds.size(); ++t) {
    if (!(thresholds[t].position_m > 0) || !(thresholds[t].rotation_deg > 0)) {
      fail("/evaluation/thresholds/" + std::to_string(t), "thresholds must be positive");
    }
  }
}

DatasetManifest ParseDatasetManifest(const Json& json, const std::string& source_path) {
  ObjectReader r(json, "", source_path);
  DatasetManifest m;
  m.source_path = source_path;
  m.schema_version = static_cast<int>(r.Int("schema_version").value_or(0));
  if (m.schema_version != 1) r.Fail("/schema_version", "unsupported schema_version (this reader knows 1)");
  m.name = r.String("name", true);
  m.title = r.String("title");
  m.description = r.String("description");
  m.license = r.String("license");
  m.units = r.String("units");
  m.citations = r.Strings("citations");
  m.import_command = r.String("import_command");
  r.Array("sources", [&](const Json& v, const std::string& p) {
    ObjectReader s(v, p, source_path);
    DatasetSource source;
    source.name = s.String("name", true);
    source.url = s.String("url");
    source.files = s.Strings("files");
    source.note = s.String("note");
    s.Finish();
    m.sources.push_back(std::move(source));
  });
  r.Array("checksums", [&](const Json& v, const std::string& p) {
    ObjectReader s(v, p, source_path);
    DatasetChecksum c;
    c.file = s.String("file", true);
    c.algorithm = s.String("algorithm", true);
    c.value = s.String("value", true);
    c.source = s.String("source", true);
    s.Finish();
    if (c.value.empty() || c.value.find_first_not_of("0123456789abcdef") != std::string::npos) {
      s.Fail(s.Pointer("value"), "expected a lower-case hex digest");
    }
    m.checksums.push_back(std::move(c));
  });
  if (const Json* v = r.Find("evaluation")) {
    ObjectReader e(*v, "/evaluation", source_path);
    e.Array("thresholds", [&](const Json& t, const std::string& p) {
      ObjectReader tr(t, p, source_path);
      DatasetThreshold threshold;
      const auto position = tr.Number("position_m");
      const auto rotation = tr.Number("rotation_deg");
      if (!position || !rotation) tr.Fail(p, "a threshold needs position_m and rotation_deg");
      threshold.position_m = *position;
      threshold.rotation_deg = *rotation;
      tr.Finish();
      m.thresholds.push_back(threshold);
    });
    m.conditions = e.Strings("conditions");
    m.evaluation_note = e.String("note");
    e.Finish();
  }
  if (const Json* v = r.Find("paper_settings"))
    m.paper_settings = ParsePaperSettings(*v, "/paper_settings", source_path);
  r.Array("items", [&](const Json& v, const std::string& p) { m.items.push_back(ParseItem(v, p, source_path)); });
  r.Array("scenes", [&](const Json& v, const std::string& p) { m.scenes.push_back(ParseScene(v, p, source_path)); });
  r.Finish();
  m.Validate();
  return m;
}

DatasetManifest ReadDatasetManifest(const std::string& path) {
  return ParseDatasetManifest(ReadJsonFile(path), path);
}

}  // namespace meshloc::mesh
