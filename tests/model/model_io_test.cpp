#include "sculptor/model/model_io.hpp"

#include <gtest/gtest.h>

#include <filesystem>

#include "sculptor/core/error.hpp"
#include "sculptor/io/npz.hpp"
#include "sculptor/model/evaluate.hpp"
#include "sculptor/model/random_model.hpp"

namespace sculptor {
namespace {

namespace fs = std::filesystem;

RandomModelOptions tiny() {
  RandomModelOptions o;
  o.mandible_rows = 5, o.mandible_cols = 6, o.maxilla_rows = 6, o.maxilla_cols = 7;
  o.face_rows = 7, o.face_cols = 8, o.num_shape = 4, o.num_trait = 3, o.num_expression = 2;
  return o;
}

class ModelIo : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / fmt::format("sculptor_model_io_{}", getpid());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(ModelIo, SaveLoadRoundTripIsBitExact) {
  const SculptorModel m = make_random_model(tiny());
  save_model(dir_ / "m.npz", m);
  const SculptorModel r = load_model(dir_ / "m.npz");
  EXPECT_EQ(r.v_template, m.v_template);
  EXPECT_EQ(r.shapedirs, m.shapedirs);
  EXPECT_EQ(r.traitdirs, m.traitdirs);
  EXPECT_EQ(r.exprdirs, m.exprdirs);
  EXPECT_EQ(r.posedirs, m.posedirs);
  EXPECT_EQ(r.lbs_weights, m.lbs_weights);
  EXPECT_EQ(Eigen::MatrixXf(r.joint_regressor), Eigen::MatrixXf(m.joint_regressor));
  ASSERT_EQ(r.parts.size(), m.parts.size());
  for (std::size_t i = 0; i < m.parts.size(); ++i) {
    EXPECT_EQ(r.parts[i].name, m.parts[i].name);
    EXPECT_EQ(r.parts[i].faces, m.parts[i].faces);
  }
  ASSERT_EQ(r.landmarks.size(), m.landmarks.size());
  EXPECT_EQ(r.landmarks[0].vertices, m.landmarks[0].vertices);
  EXPECT_EQ(r.posedirs_learned, m.posedirs_learned);
}

TEST_F(ModelIo, ExpressionNamesRoundTripAndMustMatchTheCount) {
  SculptorModel m = make_random_model(tiny());
  m.expression_names = {"jawOpen", "smile"};
  save_model(dir_ / "m.npz", m);
  EXPECT_EQ(load_model(dir_ / "m.npz").expression_names, m.expression_names);
  m.expression_names.pop_back();
  EXPECT_THROW(validate_model(m, "m.npz"), FormatError);
}

TEST_F(ModelIo, NewerMajorVersionIsRefusedNamingBothVersions) {
  save_model(dir_ / "m.npz", make_random_model(tiny()));
  io::NpzArchive npz = io::read_npz(dir_ / "m.npz");
  const std::vector<std::uint8_t> raw = npz["meta"].to_vector<std::uint8_t>();
  nlohmann::json meta = nlohmann::json::parse(raw.begin(), raw.end());
  meta["format_version"] = "2.3";
  const std::string text = meta.dump();
  npz["meta"] = io::NpyArray::from<std::uint8_t>(reinterpret_cast<const std::uint8_t*>(text.data()),
                                                 {static_cast<std::int64_t>(text.size())});
  io::write_npz(dir_ / "v2.npz", npz);
  try {
    load_model(dir_ / "v2.npz");
    FAIL() << "expected FormatError";
  } catch (const FormatError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("2.3"), std::string::npos) << msg;
    EXPECT_NE(msg.find("1.x"), std::string::npos) << msg;
  }
}

TEST_F(ModelIo, WrongShapeNamesKeyFoundAndExpected) {
  save_model(dir_ / "m.npz", make_random_model(tiny()));
  io::NpzArchive npz = io::read_npz(dir_ / "m.npz");
  const std::vector<float> zeros(10 * 3 * 4, 0.0f);
  npz["shapedirs"] = io::NpyArray::from<float>(zeros.data(), {10, 3, 4});
  io::write_npz(dir_ / "bad.npz", npz);
  try {
    load_model(dir_ / "bad.npz");
    FAIL() << "expected FormatError";
  } catch (const FormatError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("bad.npz"), std::string::npos) << msg;
    EXPECT_NE(msg.find("'shapedirs'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("[10,3,4]"), std::string::npos) << msg;
  }
  npz.erase("lbs_weights");
  io::write_npz(dir_ / "missing.npz", npz);
  EXPECT_THROW(load_model(dir_ / "missing.npz"), FormatError);
}

TEST_F(ModelIo, NaNInABasisIsRefused) {
  SculptorModel m = make_random_model(tiny());
  save_model(dir_ / "m.npz", m);
  io::NpzArchive npz = io::read_npz(dir_ / "m.npz");
  std::vector<float> t = npz["v_template"].to_vector<float>();
  t[5] = std::numeric_limits<float>::quiet_NaN();
  npz["v_template"] = io::NpyArray::from<float>(t.data(), npz["v_template"].shape);
  io::write_npz(dir_ / "nan.npz", npz);
  EXPECT_THROW(load_model(dir_ / "nan.npz"), FormatError);
}

// Builds the official dict layout in memory from one of our models.
io::PyValue official_dict(const SculptorModel& m) {
  const int Vm = m.parts[0].num_vertices, Vx = m.parts[1].num_vertices,
            Vf = m.parts[2].num_vertices;
  const int Vs = Vm + Vx, V = Vs + Vf;
  io::PyDict d;
  auto put = [&](const char* key, io::NpyArray a) {
    d.emplace_back(io::PyValue{std::string(key)}, io::PyValue{std::move(a)});
  };
  put("template_skull", io::NpyArray::from<float>(m.v_template.data(), {Vs, 3}));
  put("template_face", io::NpyArray::from<float>(m.v_template.data() + 3 * Vs, {Vf, 3}));
  auto dirs = [&](const BasisMatrix& B, int v0, int nv) {
    std::vector<float> out(static_cast<std::size_t>(B.cols()) * nv * 3);
    for (int k = 0; k < B.cols(); ++k)
      for (int v = 0; v < nv; ++v)
        for (int c = 0; c < 3; ++c)
          out[(static_cast<std::size_t>(k) * nv + v) * 3 + c] = B(3 * (v0 + v) + c, k);
    return io::NpyArray::from<float>(out.data(), {B.cols(), nv, 3});
  };
  put("skull_shape", dirs(m.shapedirs, 0, Vs));
  put("face_shape", dirs(m.shapedirs, Vs, Vf));
  put("skull_div", dirs(m.traitdirs, 0, Vs));
  put("face_div", dirs(m.traitdirs, Vs, Vf));
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> P =
      m.posedirs.transpose();
  put("pose_dir", io::NpyArray::from<float>(P.data(), {9, 3 * V}));
  put("lbs_weights", io::NpyArray::from<float>(m.lbs_weights.data(), {V, 2}));
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J =
      Eigen::MatrixXf(m.joint_regressor);
  put("J_reg", io::NpyArray::from<float>(J.data(), {2, V}));
  const std::int64_t parents[2] = {-1, 0};
  put("parents", io::NpyArray::from<std::int64_t>(parents, {2}));
  Eigen::Matrix<std::int64_t, Eigen::Dynamic, 3, Eigen::RowMajor> skull(
      m.parts[0].faces.rows() + m.parts[1].faces.rows(), 3);
  skull << m.parts[0].faces.cast<std::int64_t>(),
      (m.parts[1].faces.array() + Vm).cast<std::int64_t>();
  put("skullmesh_face", io::NpyArray::from<std::int64_t>(skull.data(), {skull.rows(), 3}));
  const Eigen::Matrix<std::int64_t, Eigen::Dynamic, 3, Eigen::RowMajor> face =
      m.parts[2].faces.cast<std::int64_t>();
  put("facialmesh_face", io::NpyArray::from<std::int64_t>(face.data(), {face.rows(), 3}));
  return io::PyValue{std::move(d)};
}

TEST(OfficialImport, RecoversPartsAndEvaluatesIdentically) {
  RandomModelOptions o = tiny();
  o.num_expression = 0;
  const SculptorModel m = make_random_model(o);
  const SculptorModel imported = import_official(official_dict(m), "test");
  ASSERT_EQ(imported.parts.size(), 3u);
  EXPECT_EQ(imported.parts[0].name, "mandible");
  EXPECT_EQ(imported.parts[0].num_vertices, m.parts[0].num_vertices);
  EXPECT_EQ(imported.parts[1].faces, m.parts[1].faces);
  EXPECT_EQ(imported.parts[2].faces, m.parts[2].faces);
  EXPECT_EQ(imported.num_trait(), m.num_trait());
  EXPECT_EQ(imported.num_shape(), m.num_shape());
  ModelParams p;
  p.shape = Eigen::VectorXf::Constant(m.num_shape(), 0.7f);
  p.trait = Eigen::VectorXf::Constant(m.num_trait(), -0.4f);
  p.jaw_rot = Eigen::Vector3f(0.2f, 0.05f, 0.0f);
  EXPECT_EQ(evaluate(imported, p), evaluate(m, p));
}

TEST(OfficialImport, MissingKeyAndBadWeightsAreClearErrors) {
  const SculptorModel m = make_random_model(tiny());
  io::PyValue d = official_dict(m);
  auto& dict = std::get<io::PyDict>(d.value);
  io::PyValue no_weights{io::PyDict(dict.begin(), dict.end())};
  auto& nw = std::get<io::PyDict>(no_weights.value);
  nw.erase(std::remove_if(nw.begin(), nw.end(),
                          [](const auto& kv) {
                            return std::get<std::string>(kv.first.value) == "lbs_weights";
                          }),
           nw.end());
  try {
    import_official(no_weights, "paradict.npy");
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("'lbs_weights'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(import_official(io::PyValue{std::string("not a dict")}, "x"), FormatError);
}

}  // namespace
}  // namespace sculptor
