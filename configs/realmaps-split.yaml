# Real-building split (by building, never by map): written by scripts/make_realmaps_split.py, seed 2026.
# Paths are relative to the realmaps folder (../shared/realmaps from the project root).
seed: 2026
counts:
  train: 53
  val: 26
  test: 16
maps:
- map: floorplans_xml/school/Borchen4_updated.xml
  source: school
  building: Borchen4
  split: train
- map: floorplans_xml/school/FALAELEM1_updated.xml
  source: school
  building: FALAELEM
  split: train
- map: floorplans_xml/school/FALAELEM2_updated.xml
  source: school
  building: FALAELEM
  split: train
- map: floorplans_xml/school/Franch1_updated.xml
  source: school
  building: Franch1
  split: train
- map: floorplans_xml/school/Histor4_updated.xml
  source: school
  building: Histor4
  split: val
- map: floorplans_xml/school/Lamuniere1_updated.xml
  source: school
  building: Lamuniere1
  split: train
- map: floorplans_xml/school/Liselotte1_updated.xml
  source: school
  building: Liselotte1
  split: test
- map: floorplans_xml/school/Neulengbach1_updated.xml
  source: school
  building: Neulengbach
  split: test
- map: floorplans_xml/school/Neulengbach2_updated.xml
  source: school
  building: Neulengbach
  split: test
- map: floorplans_xml/school/RomainRoland2_updated.xml
  source: school
  building: RomainRoland
  split: train
- map: floorplans_xml/school/RomainRolland1_updated.xml
  source: school
  building: RomainRoland
  split: train
- map: floorplans_xml/school/SKF_FloorPlan_updated.xml
  source: school
  building: SKF_FloorPlan
  split: train
- map: floorplans_xml/school/Sabadell1_updated.xml
  source: school
  building: Sabadell
  split: val
- map: floorplans_xml/school/Sabadell2_updated.xml
  source: school
  building: Sabadell
  split: val
- map: floorplans_xml/school/Sabadell3_updated.xml
  source: school
  building: Sabadell
  split: val
- map: floorplans_xml/school/Sicurezza_1_updated.xml
  source: school
  building: Sicurezza_1
  split: test
- map: floorplans_xml/school/UMTDSchoolFloorplan_updated.xml
  source: school
  building: UMTDSchoolFloorplan
  split: test
- map: floorplans_xml/school/Ursy1_updated.xml
  source: school
  building: Ursy1
  split: test
- map: floorplans_xml/school/Valleceppi_P0_updated.xml
  source: school
  building: Valleceppi
  split: train
- map: floorplans_xml/school/Valleceppi_P1_updated.xml
  source: school
  building: Valleceppi
  split: train
- map: floorplans_xml/school/VarzeaPaulistaFDE1_updated.xml
  source: school
  building: VarzeaPaulistaFDE
  split: train
- map: floorplans_xml/school/VarzeaPaulistaFDE2_updated.xml
  source: school
  building: VarzeaPaulistaFDE
  split: train
- map: floorplans_xml/school/Vieilley1_updated.xml
  source: school
  building: Vieilley1
  split: train
- map: floorplans_xml/school/Vipiteno1_updated.xml
  source: school
  building: Vipiteno
  split: train
- map: floorplans_xml/school/Vipiteno2_updated.xml
  source: school
  building: Vipiteno
  split: train
- map: floorplans_xml/school/battle_creekhs_1_updated.xml
  source: school
  building: battle_creekhs
  split: train
- map: floorplans_xml/school/battle_creekhs_2_updated.xml
  source: school
  building: battle_creekhs
  split: train
- map: floorplans_xml/school/bluefieldschoolfirstfloor_updated.xml
  source: school
  building: bluefieldschoolfirstfloor
  split: train
- map: floorplans_xml/school/bronxville_updated.xml
  source: school
  building: bronxville
  split: test
- map: floorplans_xml/school/cunningham2f_updated.xml
  source: school
  building: cunningham2f
  split: val
- map: floorplans_xml/school/hendersonhighschool_updated.xml
  source: school
  building: hendersonhighschool
  split: train
- map: floorplans_xml/school/herndon_updated.xml
  source: school
  building: herndon
  split: train
- map: floorplans_xml/school/indianhead_updated.xml
  source: school
  building: indianhead
  split: train
- map: floorplans_xml/school/millneckmanor_updated.xml
  source: school
  building: millneckmanor
  split: train
- map: floorplans_xml/school/plans1_updated.xml
  source: school
  building: plans
  split: val
- map: floorplans_xml/school/plans2_updated.xml
  source: school
  building: plans
  split: val
- map: floorplans_xml/school/putnamjuniorhigh_updated.xml
  source: school
  building: putnamjuniorhigh
  split: train
- map: floorplans_xml/school/rockislandgroundfloor_updated.xml
  source: school
  building: rockisland
  split: val
- map: floorplans_xml/school/rockislandsecondfloor_updated.xml
  source: school
  building: rockisland
  split: val
- map: floorplans_xml/school/scuola_secondaria_i_grado_mera__updated.xml
  source: school
  building: scuola_secondaria_i_grado_mera_
  split: train
- map: floorplans_xml/school/scuolasconosciuta2_updated.xml
  source: school
  building: scuolasconosciuta
  split: val
- map: floorplans_xml/school/scuolasconosciuta3_updated.xml
  source: school
  building: scuolasconosciuta
  split: val
- map: floorplans_xml/school/scuolasconosciuta_updated.xml
  source: school
  building: scuolasconosciuta
  split: val
- map: floorplans_xml/school/sidneyriver_updated.xml
  source: school
  building: sidneyriver
  split: train
- map: floorplans_xml/school/southmountainschool_1_updated.xml
  source: school
  building: southmountainschool
  split: train
- map: floorplans_xml/school/southmountainschool_2_updated.xml
  source: school
  building: southmountainschool
  split: train
- map: floorplans_xml/school/stjoseph'scatholichighschool_updated.xml
  source: school
  building: stjoseph'scatholichighschool
  split: test
- map: floorplans_xml/school/virginia_cross_updated.xml
  source: school
  building: virginia_cross
  split: val
- map: floorplans_xml/school/westasheville_updated.xml
  source: school
  building: westasheville
  split: train
- map: floorplans_xml/school/wilbraham_updated.xml
  source: school
  building: wilbraham
  split: train
- map: floorplans_xml/office/130604_Floor_Plan_with_Furniture_small.xml
  source: office
  building: 130604_Floor_Plan_with_Furniture_small
  split: test
- map: floorplans_xml/office/324-Elm-Furn-Plan.xml
  source: office
  building: 324-Elm-Furn-Plan
  split: train
- map: floorplans_xml/office/37s-floorplan-big.xml
  source: office
  building: 37s-floorplan-big
  split: train
- map: floorplans_xml/office/AtlanticSuites.xml
  source: office
  building: AtlanticSuites
  split: test
- map: floorplans_xml/office/ED21.xml
  source: office
  building: ED21
  split: train
- map: floorplans_xml/office/Milano-1.xml
  source: office
  building: Milano-1
  split: val
- map: floorplans_xml/office/Off-2.xml
  source: office
  building: Off-2
  split: train
- map: floorplans_xml/office/OfficePlan.xml
  source: office
  building: OfficePlan
  split: test
- map: floorplans_xml/office/PineCondos.xml
  source: office
  building: PineCondos
  split: train
- map: floorplans_xml/office/VILLAGE.xml
  source: office
  building: VILLAGE
  split: train
- map: floorplans_xml/office/amazing-office-floor-plans-4-executive-office-floor-plans-3082-x-1900.xml
  source: office
  building: amazing-office-floor-plans-4-executive-office-floor-plans-3082-x-1900
  split: train
- map: floorplans_xml/office/awesome-cool-office-floor-plans-with-home-office-interior-offices-for-all-facilitiesconsultant.xml
  source: office
  building: awesome-cool-office-floor-plans-with-home-office-interior-offices-for-all-facilitiesconsultant
  split: train
- map: floorplans_xml/office/chewlane.xml
  source: office
  building: chewlane
  split: train
- map: floorplans_xml/office/dentist-office-floor-plans-professional-office-space-missoula-montana-in-the-w-building-51605.xml
  source: office
  building: dentist-office-floor-plans-professional-office-space-missoula-montana-in-the-w-building-51605
  split: train
- map: floorplans_xml/office/executive-office-floor-plans-l-a622d60bb7a76a60.xml
  source: office
  building: executive-office-floor-plans-l-a622d60bb7a76a60
  split: test
- map: floorplans_xml/office/floor-1024x523.xml
  source: office
  building: floor-1024x523
  split: val
- map: floorplans_xml/office/floorplanLOWER.xml
  source: office
  building: floorplan
  split: train
- map: floorplans_xml/office/floorplanMAIN.xml
  source: office
  building: floorplan
  split: train
- map: floorplans_xml/office/magenta.xml
  source: office
  building: magenta
  split: val
- map: floorplans_xml/office/poli.xml
  source: office
  building: poli
  split: val
- map: kth/kth_50010535_PLAN1.yaml
  source: kth
  building: kth_500105
  split: train
- map: kth/kth_50010535_PLAN2.yaml
  source: kth
  building: kth_500105
  split: train
- map: kth/kth_50010536_PLAN3.yaml
  source: kth
  building: kth_500105
  split: train
- map: kth/kth_50015847.yaml
  source: kth
  building: kth_500158
  split: test
- map: kth/kth_50015848.yaml
  source: kth
  building: kth_500158
  split: test
- map: kth/kth_50037764_PLAN1.yaml
  source: kth
  building: kth_500377
  split: train
- map: kth/kth_50037765_PLAN3.yaml
  source: kth
  building: kth_500377
  split: train
- map: kth/kth_50052748.yaml
  source: kth
  building: kth_500527
  split: val
- map: kth/kth_50052749.yaml
  source: kth
  building: kth_500527
  split: val
- map: kth/kth_50052750.yaml
  source: kth
  building: kth_500527
  split: val
- map: kth/kth_50052751.yaml
  source: kth
  building: kth_500527
  split: val
- map: kth/kth_50052752.yaml
  source: kth
  building: kth_500527
  split: val
- map: kth/kth_50052753.yaml
  source: kth
  building: kth_500527
  split: val
- map: kth/kth_50052754.yaml
  source: kth
  building: kth_500527
  split: val
- map: radish_slam/acapulco.yaml
  source: radish_slam
  building: acapulco
  split: val
- map: radish_slam/belgioioso.yaml
  source: radish_slam
  building: belgioioso
  split: train
- map: radish_slam/edmonton.yaml
  source: radish_slam
  building: edmonton
  split: val
- map: radish_slam/fhw.yaml
  source: radish_slam
  building: fhw
  split: train
- map: radish_slam/infinite-corridor.yaml
  source: radish_slam
  building: infinite-corridor
  split: train
- map: strands/aaf_care_home.yaml
  source: strands
  building: aaf_care_home
  split: train
- map: strands/g4s_office.yaml
  source: strands
  building: g4s_office
  split: train
- map: strands/tsc_office.yaml
  source: strands
  building: tsc_office
  split: train
- map: strands/umic_first_floor.yaml
  source: strands
  building: umic_first_floor
  split: train
- map: domestic/brsu_c069_lab.yaml
  source: domestic
  building: brsu_c069_lab
  split: test
- map: domestic/wrs20_apartment.yaml
  source: domestic
  building: wrs20_apartment
  split: test
