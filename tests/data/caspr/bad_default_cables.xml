<?xml version="1.0" encoding="utf-8"?>
<!DOCTYPE cables [
  <!ATTLIST cable_set id ID #REQUIRED>
]>

<cables default_cable_set="missing">
  <cable_set id="original">
    <cable_ideal name="cable 1" attachment_reference="com">
      <properties>
        <force_min>0.5</force_min>
        <force_max>60</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-1.1 -1.05 0.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.13 -0.14 0.0</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 2" attachment_reference="com">
      <properties>
        <force_min>0.5</force_min>
        <force_max>60</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>1.1 -1.05 0.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>-0.17 -0.14 0.0</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 3" attachment_reference="com">
      <properties>
        <force_min>0.5</force_min>
        <force_max>60</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>1</link>
          <location>-0.17 0.16 0.0</location>
        </attachment>
        <attachment>
          <link>0</link>
          <location>1.1 1.05 0.0</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 4" attachment_reference="com">
      <properties>
        <force_min>0.5</force_min>
        <force_max>60</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-1.1 1.05 0.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.13 0.16 0.0</location>
        </attachment>
      </attachments>
    </cable_ideal>
  </cable_set>
  <cable_set id="other">
    <cable_ideal name="cable 1" attachment_reference="com">
      <properties>
        <force_min>0.5</force_min>
        <force_max>60</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-1.1 -1.05 0.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.13 -0.14 0.0</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 2" attachment_reference="com">
      <properties>
        <force_min>0.5</force_min>
        <force_max>60</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>1.1 -1.05 0.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>-0.17 -0.14 0.0</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 3" attachment_reference="com">
      <properties>
        <force_min>0.5</force_min>
        <force_max>60</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>1</link>
          <location>-0.17 0.16 0.0</location>
        </attachment>
        <attachment>
          <link>0</link>
          <location>1.1 1.05 0.0</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 4" attachment_reference="com">
      <properties>
        <force_min>0.5</force_min>
        <force_max>60</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-1.1 1.05 0.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.13 0.16 0.0</location>
        </attachment>
      </attachments>
    </cable_ideal>
  </cable_set>
</cables>
