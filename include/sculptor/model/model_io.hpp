#pragma once
// Model files: our versioned .npz (opens with numpy.load) and the official SCULPTOR release
// file `paradict.npy` (a pickled dict, read with the restricted unpickler).
//
// .npz keys (format 1.x): meta (UTF-8 JSON as uint8 bytes: json.loads(bytes(f['meta']))),
// v_template f4[V,3], part_ranges i4[P,2] (first vertex, count; names in meta.parts),
// faces_<part> i4[F,3] (part-local), shapedirs f4[S,V,3], traitdirs f4[D,V,3],
// exprdirs f4[E,V_face,3], posedirs f4[9,V,3] (bases component-major, as the official release
// stores them: v = v_template + np.tensordot(betas, shapedirs, 1)), lbs_weights f4[V,2],
// joint_regressor f4[2,V],
// parents i4[2], landmarks_<group>_vertices i4[n,3] and _weights f4[n,3] (names in
// meta.landmarks), and optionally uv f4[V_face,2], tex_mean f4[H,W,3], tex_basis f4[A,H,W,3].
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "sculptor/io/pickle.hpp"
#include "sculptor/model/model.hpp"

namespace sculptor {

// Loads our .npz, or an official `.npy` (converted on the fly by import_official).
// Throws FormatError naming the file and field; refuses a newer major format version.
SculptorModel load_model(const std::filesystem::path& path);

// Saves our .npz (stored, not deflated: loading is then a copy at disk speed). Atomic.
void save_model(const std::filesystem::path& path, const SculptorModel& model);

// Maps the official file onto our model: vertex order kept (skull, then face); mandible vs
// maxilla found from the skinning weights (jaw weight > 0.5); coefficient order of the official
// layer (trait first, then shape) split into traitdirs and shapedirs.
SculptorModel import_official(const io::PyValue& paradict, const std::string& context);

// The meta JSON our files carry (format version, units, axes, counts, parts, landmarks).
nlohmann::json model_meta(const SculptorModel& model);

}  // namespace sculptor
